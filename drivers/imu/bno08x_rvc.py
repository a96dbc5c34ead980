"""BNO08x UART-RVC ("robot vacuum cleaner") mode: wire format and meaning, no I/O.

With the PS0 pin strapped for RVC, the BNO080/BNO085/BNO086 streams one 19-byte frame
every 10 ms (100 Hz) at 115200 baud, 8N1, and listens to nothing:

=======  ==========================================================================
bytes    content
=======  ==========================================================================
0–1      header ``0xAA 0xAA``
2        index, a counter 0–255 incremented per frame
3–8      yaw, pitch, roll: little-endian int16 in 0.01° (yaw ±180°, pitch ±90°,
         roll ±180°); the rotations apply in the order yaw, pitch, roll (Z-Y-X)
9–14     acceleration x, y, z: little-endian int16 in mg (1 mg = 9.80665e-3 m/s²)
15–17    reserved, zero in the original datasheet (later firmware reports motion
         intent and motion request there); read but not interpreted
18       checksum: low byte of the sum of bytes 2–17
=======  ==========================================================================

Sources: Hillcrest Laboratories, BNO080 datasheet 1000-3927 (October 2017), §1.3.5
"UART-RVC interface" and §1.3.5.2 "UART-RVC protocol", Figure 1-25, including the
worked example ``AA AA DE 01 00 92 FF 25 08 8D FE EC FF D1 03 00 00 00 E7`` pinned in
the tests; Adafruit's ``Adafruit_BNO08x_RVC`` (Arduino) ``read()``, which sums the same
16 bytes and reads the angles in the order yaw, pitch, roll.

Units here: rad for angles, m/s² for acceleration.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

from drivers.imu.protocol import Euler, ImuProtocol, ParseStats

HEADER = b"\xaa\xaa"
FRAME_LENGTH = 19
BAUD_RATE = 115200
OUTPUT_RATE_HZ = 100.0

STANDARD_GRAVITY = 9.80665  # m/s²
ANGLE_LSB = math.radians(0.01)  # rad per count
ACCEL_LSB = STANDARD_GRAVITY / 1000.0  # m/s² per count (1 mg)

_BODY = struct.Struct("<B6h3B")  # index, yaw, pitch, roll, ax, ay, az, 3 reserved
_ANGLE_LIMITS = (180.0, 90.0, 180.0)  # yaw, pitch, roll [°]


class RvcFrame(NamedTuple):
    """One UART-RVC report: the datasheet's Index, sensor attitude [rad], acceleration [m/s²]."""

    counter: int
    yaw: float
    pitch: float
    roll: float
    x: float
    y: float
    z: float


def checksum(data: bytes) -> int:
    """Low byte of the sum of ``data`` (bytes 2–17 of a frame)."""
    return sum(data) & 0xFF


def _angle_count(angle: float, limit_deg: float, what: str) -> int:
    raw = round(math.degrees(angle) * 100.0) if math.isfinite(angle) else None
    if raw is None or abs(raw) > limit_deg * 100:
        raise ValueError(f"{what} {angle!r} rad is outside the UART-RVC range ±{limit_deg:g}°")
    return raw


def _accel_count(value: float, what: str) -> int:
    raw = round(value / ACCEL_LSB) if math.isfinite(value) else None
    if raw is None or not -32768 <= raw <= 32767:
        raise ValueError(f"{what} {value!r} m/s² is outside the int16 mg range")
    return raw


def encode(value: RvcFrame) -> bytes:
    """Wire bytes of one report (quantised to 0.01° and 1 mg; reserved bytes zero)."""
    if not 0 <= value.counter <= 255:
        raise ValueError(f"UART-RVC index {value.counter!r} is not in 0..255")
    body = _BODY.pack(
        value.counter,
        _angle_count(value.yaw, _ANGLE_LIMITS[0], "yaw"),
        _angle_count(value.pitch, _ANGLE_LIMITS[1], "pitch"),
        _angle_count(value.roll, _ANGLE_LIMITS[2], "roll"),
        _accel_count(value.x, "acceleration x"),
        _accel_count(value.y, "acceleration y"),
        _accel_count(value.z, "acceleration z"),
        0,
        0,
        0,
    )
    return HEADER + body + bytes((checksum(body),))


def parse(buffer: bytes) -> tuple[list[RvcFrame], bytes, ParseStats]:
    """Frames in ``buffer``, the tail to keep for the next call, and what was discarded.

    A header whose frame fails the checksum is skipped one byte at a time, so a real
    frame that starts inside it (say after a lone 0xAA of line noise) is still found.
    """
    frames: list[RvcFrame] = []
    bad = resyncs = 0
    skipping = False
    n = len(buffer)
    i = 0
    while True:
        j = buffer.find(HEADER, i)
        if j < 0:
            # A final lone 0xAA may be the first header byte of the next frame.
            j = n - 1 if n > i and buffer[n - 1] == 0xAA else n
        if j > i and not skipping:
            resyncs += 1
            skipping = True
        if n - j < FRAME_LENGTH:
            i = j
            break
        if sum(buffer[j + 2 : j + 18]) & 0xFF == buffer[j + 18]:
            index, yaw, pitch, roll, ax, ay, az, _, _, _ = _BODY.unpack_from(buffer, j + 2)
            frames.append(
                RvcFrame(
                    index,
                    yaw * ANGLE_LSB,
                    pitch * ANGLE_LSB,
                    roll * ANGLE_LSB,
                    ax * ACCEL_LSB,
                    ay * ACCEL_LSB,
                    az * ACCEL_LSB,
                )
            )
            i = j + FRAME_LENGTH
            skipping = False
            continue
        bad += 1
        i = j + 1
        if not skipping:
            resyncs += 1
            skipping = True
    return frames, bytes(buffer[i:]), ParseStats(bad, resyncs, 0)


def attitude(value: object) -> Euler | None:
    """Sensor attitude (roll, pitch, yaw) [rad] of a report."""
    if isinstance(value, RvcFrame):
        return (value.roll, value.pitch, value.yaw)
    return None


PROTOCOL = ImuProtocol(
    name="bno08x-rvc",
    baud_rates=(BAUD_RATE,),
    parse=parse,
    attitude=attitude,
)
