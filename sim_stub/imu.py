"""A simulated serial IMU behind a pty: WitMotion or BNO08x UART-RVC frames from the plant.

:class:`SimImu` opens a pseudo-terminal and, on its own thread, samples
``attitude_source()`` (the plant's body roll, pitch, yaw [rad], called from that thread,
so it must be safe to call there) at ``rate_hz`` and writes what a real sensor mounted
on that body would stream to the pty's master side. The driver opens ``.port`` (the
slave path) exactly as it would open ``/dev/ttyUSB0``. Everything lives in the instance,
so several can run side by side or in a separate simulator process.

Per sample:

- **witmotion**: the factory-default content, four 11-byte frames: acceleration
  (gravity's specific force in the sensor frame), angular velocity (from the rotation
  between this sample and the previous one, saturating at ±2000 °/s), angle, and a
  magnetic frame (a fixed field, for the driver to skip) — 44 bytes.
- **bno08x-rvc**: one 19-byte frame with the index counting up, angles, acceleration.

Contract honoured: the sensor's Z-Y-X attitude convention and units, quantisation,
the mounting rotation (a sensor turned on the body reports the turned attitude), only
the output rates the devices offer (WitMotion 0.2–200 Hz, RVC fixed at 100 Hz), only
their baud rates, and the wire capacity (a rate whose bytes do not fit the baud rate is
refused). If the host stops reading, the pty buffer fills and further bytes are dropped
and counted, like a UART overrun. Bytes the host sends are read and discarded.

Faults to inject while running: :meth:`go_quiet` / :meth:`resume` (sensor hung or
cable cut), :meth:`corrupt_checksums` (the next frames fail their checksum),
:meth:`inject_garbage` (line noise before the next sample). An exception from
``attitude_source`` stops the output and is raised again by :meth:`close`.

Not modelled: the byte-by-byte pacing of a sample on the wire (a sample's bytes arrive
together at its sample time), sensor noise, bias and drift, fusion filter lag,
magnetometer physics, WitMotion configuration commands and the automatic rate
reduction at low baud rates, baud mismatch and UART framing errors.
"""

from __future__ import annotations

import math
import os
import threading
import time
import tty
from collections.abc import Callable
from types import TracebackType

from drivers.imu import bno08x_rvc, witmotion
from drivers.imu.mounting import (
    Matrix,
    Mounting,
    MountingSpec,
    apply,
    euler,
    multiply,
    rotation,
    transpose,
)
from drivers.imu.reader import PROTOCOLS

AttitudeSource = Callable[[], tuple[float, float, float]]

_BYTES_PER_SAMPLE = {"witmotion": 4 * witmotion.FRAME_LENGTH, "bno08x-rvc": bno08x_rvc.FRAME_LENGTH}
_BITS_PER_BYTE = 10  # 8N1: start, eight data bits, stop
_GRAVITY = (0.0, 0.0, witmotion.STANDARD_GRAVITY)  # specific force at rest, world frame
_FIELD = (220.0, 0.0, -420.0)  # magnetic field, world frame [raw counts]
_GYRO_LIMIT = 32767 * witmotion.GYRO_LSB  # rad/s
_TEMPERATURE = 25.0  # °C
_VERSION = 0x3F9  # the version word of the simulated WitMotion firmware


class SimImu:
    """A WitMotion or BNO08x UART-RVC sensor on a pty (see the module docstring).

    ``protocol``: ``"witmotion"`` or ``"bno08x-rvc"``; ``rate_hz``: samples per second;
    ``attitude_source``: returns the body's roll, pitch, yaw [rad]; ``baud``: the line
    rate the device is configured for; ``mounting``: the sensor's orientation on the
    body, as for :class:`drivers.imu.ImuReader`.
    """

    def __init__(
        self,
        protocol: str,
        rate_hz: float,
        attitude_source: AttitudeSource,
        *,
        baud: int = 115200,
        mounting: MountingSpec = (0.0, 0.0, 0.0),
    ) -> None:
        if not isinstance(protocol, str) or protocol not in PROTOCOLS:
            raise ValueError(
                f"unknown IMU protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}"
            )
        rates = (
            witmotion.OUTPUT_RATES_HZ if protocol == "witmotion" else (bno08x_rvc.OUTPUT_RATE_HZ,)
        )
        if rate_hz not in rates:
            raise ValueError(
                f"a {protocol} sensor outputs at {', '.join(f'{r:g}' for r in rates)} Hz, "
                f"not {rate_hz!r}"
            )
        if isinstance(baud, bool) or baud not in PROTOCOLS[protocol].baud_rates:
            raise ValueError(
                f"{protocol} does not run at {baud!r} baud; supported: "
                f"{', '.join(str(b) for b in PROTOCOLS[protocol].baud_rates)}"
            )
        needed = rate_hz * _BYTES_PER_SAMPLE[protocol] * _BITS_PER_BYTE
        if needed > baud:
            raise ValueError(
                f"{rate_hz:g} Hz × {_BYTES_PER_SAMPLE[protocol]} bytes needs {needed:.0f} bit/s, "
                f"more than {baud} baud carries"
            )
        if not callable(attitude_source):
            raise ValueError(f"attitude_source must be callable, got {attitude_source!r}")
        self._protocol = protocol
        self._period = 1.0 / rate_hz
        self._source = attitude_source
        self._mounting = Mounting(mounting)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: Exception | None = None
        self._quiet = False
        self._corrupt = 0
        self._garbage = b""
        self._previous: tuple[Matrix, float] | None = None
        self._counter = 0
        self.samples = 0
        self.frames = 0
        self.dropped_bytes = 0
        self._master, self._slave = os.openpty()
        try:
            tty.setraw(self._slave)  # no echo, no newline translation before the driver opens
            os.set_blocking(self._master, False)
            self._port = os.ttyname(self._slave)
        except OSError:
            self._close_pty()
            raise

    @property
    def port(self) -> str:
        """Path of the pty the driver opens."""
        return self._port

    def start(self) -> None:
        """Start streaming; a sensor starts once."""
        if self._master < 0 or self._thread is not None:
            raise RuntimeError("SimImu can be started once, before close()")
        self._thread = threading.Thread(target=self._run, name=f"SimImu {self._port}", daemon=True)
        self._thread.start()

    def go_quiet(self) -> None:
        """Stop sending (the sensor hangs or its cable is cut) until :meth:`resume`."""
        with self._lock:
            self._quiet = True

    def resume(self) -> None:
        with self._lock:
            self._quiet = False

    def corrupt_checksums(self, count: int) -> None:
        """Send the next ``count`` frames with a wrong checksum byte."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"count must be a non-negative int, got {count!r}")
        with self._lock:
            self._corrupt += count

    def inject_garbage(self, data: bytes) -> None:
        """Send ``data`` once, just before the next sample's frames."""
        if not isinstance(data, bytes | bytearray):
            raise ValueError(f"garbage must be bytes, got {type(data).__name__}")
        with self._lock:
            self._garbage += bytes(data)

    def close(self) -> None:
        """Stop the thread and close the pty; re-raises an ``attitude_source`` failure."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._close_pty()
        if self._error is not None:
            error, self._error = self._error, None
            raise RuntimeError(f"SimImu attitude source failed: {error!r}") from error

    def __enter__(self) -> SimImu:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.wait(max(0.0, deadline - time.monotonic())):
            try:
                self._sample(time.monotonic())
            except Exception as err:  # surfaced by close(); a dead source means a dead sensor
                self._error = err
                return
            deadline += self._period
            behind = math.floor((time.monotonic() - deadline) / self._period)
            if behind > 0:  # a loaded machine stalled this thread: skip samples, keep phase
                deadline += behind * self._period

    def _sample(self, now: float) -> None:
        self._discard_host_bytes()
        with self._lock:
            if self._quiet:
                return
            garbage, self._garbage = self._garbage, b""
        roll, pitch, yaw = self._source()
        sensor = multiply(rotation(roll, pitch, yaw), self._mounting.matrix)
        frames = self._frames(sensor, self._rates(sensor, now))
        with self._lock:
            corrupt = min(self._corrupt, len(frames))
            self._corrupt -= corrupt
        for k in range(corrupt):
            frames[k] = frames[k][:-1] + bytes((frames[k][-1] ^ 0xFF,))
        self._write(garbage + b"".join(frames))
        self.samples += 1
        self.frames += len(frames)

    def _rates(self, sensor: Matrix, now: float) -> tuple[float, float, float]:
        """Angular velocity in the sensor frame [rad/s] from the last two samples."""
        previous, self._previous = self._previous, (sensor, now)
        if previous is None or now <= previous[1]:
            return (0.0, 0.0, 0.0)
        step = multiply(transpose(previous[0]), sensor)
        dt2 = 2.0 * (now - previous[1])
        rates = (
            (step[2][1] - step[1][2]) / dt2,
            (step[0][2] - step[2][0]) / dt2,
            (step[1][0] - step[0][1]) / dt2,
        )
        return (
            max(-_GYRO_LIMIT, min(_GYRO_LIMIT, rates[0])),
            max(-_GYRO_LIMIT, min(_GYRO_LIMIT, rates[1])),
            max(-_GYRO_LIMIT, min(_GYRO_LIMIT, rates[2])),
        )

    def _frames(self, sensor: Matrix, rates: tuple[float, float, float]) -> list[bytes]:
        roll, pitch, yaw = euler(sensor)
        to_sensor = transpose(sensor)
        ax, ay, az = apply(to_sensor, _GRAVITY)
        if self._protocol == "bno08x-rvc":
            counter, self._counter = self._counter, (self._counter + 1) % 256
            return [bno08x_rvc.encode(bno08x_rvc.RvcFrame(counter, yaw, pitch, roll, ax, ay, az))]
        hx, hy, hz = apply(to_sensor, _FIELD)
        return [
            witmotion.encode(witmotion.Acceleration(ax, ay, az, _TEMPERATURE)),
            witmotion.encode(witmotion.AngularVelocity(*rates, _TEMPERATURE)),
            witmotion.encode(witmotion.Angle(roll, pitch, yaw, _VERSION)),
            witmotion.frame(witmotion.MAGNETIC, (round(hx), round(hy), round(hz), 2500)),
        ]

    def _write(self, data: bytes) -> None:
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            written = 0
        self.dropped_bytes += len(data) - written

    def _discard_host_bytes(self) -> None:
        try:
            while os.read(self._master, 4096):
                pass
        except BlockingIOError:
            pass
