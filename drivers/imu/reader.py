"""The serial IMU driver: body attitude from a WitMotion or BNO08x UART-RVC stream.

:class:`ImuReader` owns one serial port opened with ``serial.serial_for_url()``, so a
device path, a pty, ``loop://`` or ``spy://`` all work. It never writes to the sensor
(both protocols stream on their own) and never blocks: each tick the service calls
``poll(now)`` in the collect stage (docs/design.md §2), which reads whatever has arrived, parses
it (``rest`` carries a partial frame to the next tick) and keeps the latest attitude,
turned into the body's by the mounting rotation (:mod:`drivers.imu.mounting`).

Inside the tick nothing raises for device faults: a failed read (adapter unplugged,
pty closed) is counted in ``counters.io_errors`` and described by ``fault``, and the
attitude simply ages until ``is_stale(now)`` says so, which is what the fault policy
reads. Exceptions are for configuration (``ValueError``, before anything is opened), a
port that cannot be opened (:class:`DeviceNotAvailableError`) and use after ``close()``
(:class:`DeviceIOError`).

Times are the caller's monotonic clock in seconds. An attitude is stamped with the
``now`` of the poll that received it: the sensor measured it earlier, by up to one poll
interval (one tick, when the service polls every tick) plus the wire time of the frame
(1.7 ms for the 19-byte RVC frame at 115200 baud) plus the sensor's own latency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import TracebackType
from typing import NamedTuple

import serial

from drivers.errors import DeviceIOError, DeviceNotAvailableError
from drivers.imu import bno08x_rvc, witmotion
from drivers.imu.mounting import Mounting, MountingSpec
from drivers.imu.protocol import ImuProtocol

PROTOCOLS: dict[str, ImuProtocol] = {p.name: p for p in (witmotion.PROTOCOL, bno08x_rvc.PROTOCOL)}


class ImuSample(NamedTuple):
    """One IMU reading: the body attitude, Z-Y-X roll, pitch, yaw [rad], and the poll time it
    arrived [s]."""

    roll: float
    pitch: float
    yaw: float
    timestamp: float


@dataclass(frozen=True)
class ImuCounters:
    """Totals since the port was opened.

    ``frames``: checksum-valid frames, decoded or ignored types alike; ``ignored``: the
    part of those of a type the driver skips (WitMotion magnetic, time, ...);
    ``checksum_errors`` and ``resyncs`` as in :class:`drivers.imu.protocol.ParseStats`;
    ``io_errors``: polls whose read failed; ``bytes``: bytes received.
    """

    frames: int
    checksum_errors: int
    resyncs: int
    ignored: int
    io_errors: int
    bytes: int


class ImuReader:
    """Latest body attitude from a serial IMU (see the module docstring).

    ``url_or_path``: device path or pyserial URL. ``protocol``: ``"witmotion"`` or
    ``"bno08x-rvc"``. ``baud``: one the protocol supports (WitMotion 4800–921600, factory
    default 9600; UART-RVC only 115200). ``mounting``: the sensor's orientation on the
    body, Z-Y-X (roll, pitch, yaw) [rad] or a 3×3 rotation matrix. ``stale_after`` [s]:
    how old the latest attitude may be before ``is_stale`` reports it.
    """

    def __init__(
        self,
        url_or_path: str,
        protocol: str = "witmotion",
        baud: int = 115200,
        mounting: MountingSpec = (0.0, 0.0, 0.0),
        stale_after: float = 0.1,
    ) -> None:
        if not isinstance(url_or_path, str) or not url_or_path:
            raise ValueError(f"IMU port must be a device path or URL, got {url_or_path!r}")
        if not isinstance(protocol, str) or protocol not in PROTOCOLS:
            raise ValueError(
                f"unknown IMU protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}"
            )
        spec = PROTOCOLS[protocol]
        if isinstance(baud, bool) or baud not in spec.baud_rates:
            raise ValueError(
                f"{protocol} does not run at {baud!r} baud; supported: "
                f"{', '.join(str(b) for b in spec.baud_rates)}"
            )
        if isinstance(stale_after, bool) or not (
            isinstance(stale_after, int | float) and 0.0 < stale_after < math.inf
        ):
            raise ValueError(
                f"stale_after must be a positive number of seconds, got {stale_after!r}"
            )
        self._mounting = Mounting(mounting)
        self._protocol = spec
        self._url = url_or_path
        self._stale_after = float(stale_after)
        try:
            port = serial.serial_for_url(url_or_path, baudrate=baud, timeout=0, exclusive=True)
        except (OSError, ValueError) as err:
            raise DeviceNotAvailableError(f"cannot open IMU port {url_or_path!r}: {err}") from err
        try:
            # Whatever the OS buffered before we opened is old; the first attitude must be new.
            port.reset_input_buffer()
        except OSError as err:
            port.close()
            raise DeviceNotAvailableError(
                f"IMU port {url_or_path!r} failed right after opening: {err}"
            ) from err
        self._port: serial.SerialBase | None = port
        self._rest = b""
        self._attitude: ImuSample | None = None
        self._fault: str | None = None
        self._frames = self._checksum_errors = self._resyncs = 0
        self._ignored = self._io_errors = self._bytes = 0

    @property
    def protocol(self) -> str:
        return self._protocol.name

    @property
    def port(self) -> str:
        return self._url

    @property
    def stale_after(self) -> float:
        return self._stale_after

    def poll(self, now: float) -> None:
        """Read and parse whatever arrived, without blocking; ``now`` [s] stamps it."""
        if self._port is None:
            raise DeviceIOError(f"IMU reader on {self._url!r} is closed")
        if not math.isfinite(now):
            raise ValueError(f"poll time must be finite, got {now!r}")
        try:
            waiting = self._port.in_waiting
            data = self._port.read(waiting) if waiting else b""
        except OSError as err:  # serial.SerialException is an OSError
            self._io_errors += 1
            self._fault = f"port {self._url}: {err}"  # worded like a joint bus's (issue 11)
            return
        self._fault = None
        if not data:
            return
        self._bytes += len(data)
        frames, self._rest, stats = self._protocol.parse(self._rest + data)
        self._frames += len(frames) + stats.ignored
        self._ignored += stats.ignored
        self._checksum_errors += stats.checksum_errors
        self._resyncs += stats.resyncs
        for frame in reversed(frames):
            sensor = self._protocol.attitude(frame)
            if sensor is not None:
                roll, pitch, yaw = self._mounting.body_attitude(*sensor)
                self._attitude = ImuSample(roll, pitch, yaw, now)
                break

    @property
    def attitude(self) -> ImuSample | None:
        """The latest body attitude, or None before the first attitude frame."""
        return self._attitude

    def is_stale(self, now: float) -> bool:
        """True without an attitude, or when the latest is older than ``stale_after``."""
        if self._attitude is None:
            return True
        # Written so that a NaN ``now`` counts as stale rather than fresh.
        return not now - self._attitude.timestamp <= self._stale_after

    @property
    def fault(self) -> str | None:
        """Why the last poll's read failed, or None if it succeeded."""
        return self._fault

    @property
    def counters(self) -> ImuCounters:
        return ImuCounters(
            frames=self._frames,
            checksum_errors=self._checksum_errors,
            resyncs=self._resyncs,
            ignored=self._ignored,
            io_errors=self._io_errors,
            bytes=self._bytes,
        )

    def close(self) -> None:
        """Close the port; safe to call twice."""
        if self._port is not None:
            port, self._port = self._port, None
            port.close()

    def __enter__(self) -> ImuReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
