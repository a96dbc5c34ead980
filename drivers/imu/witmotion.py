"""WitMotion serial protocol ("WIT standard protocol"): wire format and meaning, no I/O.

Every frame is 11 bytes: ``0x55``, a type byte, four little-endian signed 16-bit words,
and a checksum that is the low byte of the sum of the first ten bytes. Types 0x50–0x5A
exist (time, acceleration, angular velocity, angle, magnetic field, port status,
pressure, GPS, ...); this module decodes the three an attitude driver needs and skips
the others as valid but ignored frames:

=====  ==============================  ============================================
type   words                           scaling
=====  ==============================  ============================================
0x51   ax, ay, az, temperature         a = raw / 32768 · 16 g;  T = raw / 100 °C
0x52   wx, wy, wz, temperature         w = raw / 32768 · 2000 °/s;  T = raw / 100 °C
0x53   roll, pitch, yaw, version       angle = raw / 32768 · 180°
=====  ==============================  ============================================

Angles are Z-Y-X Euler angles of the sensor frame (first yaw about z, then pitch about
y, then roll about x), z up; pitch spans ±90°, roll and yaw ±180°. Older modules (JY61)
put a temperature in the angle frame's last word; it is kept raw as ``version``.
Factory defaults: 9600 baud, 10 Hz, content 0x51–0x54 (44 bytes per sample).

Sources: WitMotion WT901 datasheet v20-0702, §5.1.2–5.1.5 (output frames, formulas,
checksum, coordinate note) and §5.2.8 (return content bits 0x50–0x5A); HWT905-TTL
datasheet v20-0707, §5.2.9–5.2.10 (return rates, baud rates); WitMotion's own parser
``WITMOTION/WitStandardProtocol_JY901: ESP32/main/wit_c_sdk.c`` (``WitSerialDataIn``:
resync on 0x55, sum of ten bytes).

Units here: m/s², rad/s, rad, °C (standard gravity 9.80665 m/s²).
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

from drivers.imu.protocol import Euler, ImuProtocol, ParseStats

HEADER = 0x55
FRAME_LENGTH = 11
ACCELERATION = 0x51
ANGULAR_VELOCITY = 0x52
ANGLE = 0x53
MAGNETIC = 0x54
FIRST_TYPE, LAST_TYPE = 0x50, 0x5A

BAUD_RATES = (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
OUTPUT_RATES_HZ = (0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 125.0, 200.0)

STANDARD_GRAVITY = 9.80665  # m/s²
ACCEL_LSB = 16.0 * STANDARD_GRAVITY / 32768.0  # m/s² per count
GYRO_LSB = math.radians(2000.0) / 32768.0  # rad/s per count
ANGLE_LSB = math.pi / 32768.0  # rad per count
TEMPERATURE_LSB = 0.01  # °C per count

_WORDS = struct.Struct("<4h")


class Acceleration(NamedTuple):
    """Type 0x51: specific force along the sensor axes [m/s²], board temperature [°C]."""

    x: float
    y: float
    z: float
    temperature: float


class AngularVelocity(NamedTuple):
    """Type 0x52: rotation rate about the sensor axes [rad/s], temperature [°C]."""

    x: float
    y: float
    z: float
    temperature: float


class Angle(NamedTuple):
    """Type 0x53: Z-Y-X Euler angles of the sensor [rad] and the firmware version word."""

    roll: float
    pitch: float
    yaw: float
    version: int


Frame = Acceleration | AngularVelocity | Angle


def checksum(data: bytes) -> int:
    """Low byte of the sum of ``data`` (the first ten bytes of a frame)."""
    return sum(data) & 0xFF


def frame(kind: int, words: tuple[int, int, int, int]) -> bytes:
    """Wire bytes of one frame of type ``kind`` carrying four signed 16-bit ``words``."""
    if not FIRST_TYPE <= kind <= LAST_TYPE:
        raise ValueError(f"WitMotion frame type 0x{kind:02X} is not in 0x50..0x5A")
    if len(words) != 4 or any(not -32768 <= w <= 32767 for w in words):
        raise ValueError(f"WitMotion frames carry four int16 words, got {words!r}")
    body = bytes((HEADER, kind)) + _WORDS.pack(*words)
    return body + bytes((checksum(body),))


def _count(value: float, lsb: float, what: str) -> int:
    raw = round(value / lsb) if math.isfinite(value) else None
    if raw is None or not -32768 <= raw <= 32767:
        raise ValueError(f"{what} {value!r} is outside the WitMotion range ±{32768 * lsb:g}")
    return raw


def _angle_count(angle: float) -> int:
    # ±180° share one code (−32768): wrap instead of overflowing.
    if not math.isfinite(angle):
        raise ValueError(f"angle {angle!r} is not finite")
    return (round(angle / ANGLE_LSB) + 32768) % 65536 - 32768


def encode(value: Frame) -> bytes:
    """Wire bytes of a decoded frame (quantised to the protocol's resolution)."""
    if isinstance(value, Angle):
        words = (
            _angle_count(value.roll),
            _angle_count(value.pitch),
            _angle_count(value.yaw),
            value.version,
        )
        return frame(ANGLE, words)
    if isinstance(value, Acceleration):
        lsb, kind = ACCEL_LSB, ACCELERATION
    else:
        lsb, kind = GYRO_LSB, ANGULAR_VELOCITY
    name = type(value).__name__.lower()
    return frame(
        kind,
        (
            _count(value.x, lsb, f"{name} x"),
            _count(value.y, lsb, f"{name} y"),
            _count(value.z, lsb, f"{name} z"),
            _count(value.temperature, TEMPERATURE_LSB, "temperature"),
        ),
    )


def decode(kind: int, words: tuple[int, ...]) -> Frame | None:
    """The meaning of a checksum-valid frame, or None for a type this module skips."""
    a, b, c, d = words
    if kind == ANGLE:
        return Angle(a * ANGLE_LSB, b * ANGLE_LSB, c * ANGLE_LSB, d)
    if kind == ACCELERATION:
        return Acceleration(a * ACCEL_LSB, b * ACCEL_LSB, c * ACCEL_LSB, d * TEMPERATURE_LSB)
    if kind == ANGULAR_VELOCITY:
        return AngularVelocity(a * GYRO_LSB, b * GYRO_LSB, c * GYRO_LSB, d * TEMPERATURE_LSB)
    return None


def parse(buffer: bytes) -> tuple[list[Frame], bytes, ParseStats]:
    """Frames in ``buffer``, the tail to keep for the next call, and what was discarded.

    Resynchronises byte by byte: a header with an unknown type byte or a bad checksum
    is skipped one byte at a time, so a real frame starting inside it is still found.
    """
    frames: list[Frame] = []
    bad = resyncs = ignored = 0
    skipping = False
    n = len(buffer)
    i = 0
    while True:
        j = buffer.find(HEADER, i)
        if j < 0:
            j = n
        if j > i and not skipping:
            resyncs += 1
            skipping = True
        if n - j < 2:
            i = j
            break
        kind = buffer[j + 1]
        if FIRST_TYPE <= kind <= LAST_TYPE:
            if n - j < FRAME_LENGTH:
                i = j
                break
            if sum(buffer[j : j + 10]) & 0xFF == buffer[j + 10]:
                decoded = decode(kind, _WORDS.unpack_from(buffer, j + 2))
                if decoded is None:
                    ignored += 1
                else:
                    frames.append(decoded)
                i = j + FRAME_LENGTH
                skipping = False
                continue
            bad += 1
        i = j + 1
        if not skipping:
            resyncs += 1
            skipping = True
    return frames, bytes(buffer[i:]), ParseStats(bad, resyncs, ignored)


def attitude(value: object) -> Euler | None:
    """Sensor attitude carried by a decoded frame (only angle frames carry one)."""
    if isinstance(value, Angle):
        return (value.roll, value.pitch, value.yaw)
    return None


PROTOCOL = ImuProtocol(
    name="witmotion",
    baud_rates=BAUD_RATES,
    parse=parse,
    attitude=attitude,
)
