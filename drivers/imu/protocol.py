"""What every serial IMU protocol module provides to the reader and the simulator.

A protocol module (``witmotion``, ``bno08x_rvc``) is pure: bytes in, frames out, no I/O.
Its ``parse(buffer)`` returns ``(frames, rest, stats)``: the complete, checksum-valid
frames found in ``buffer`` in order, the unconsumed tail that may still become a frame
(always shorter than one frame), and :class:`ParseStats` counting what was thrown away.
Feeding ``rest + new_bytes`` to the next call recovers frames split across reads.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

#: Sensor-frame attitude: roll, pitch, yaw [rad], right-handed Z-Y-X Euler angles.
Euler = tuple[float, float, float]


@dataclass(frozen=True)
class ParseStats:
    """What one ``parse`` call discarded.

    ``checksum_errors``: complete candidate frames (header and, for WitMotion, a known
    type byte) whose checksum did not match. ``resyncs``: runs of bytes skipped to find
    the next frame start (one run counts once; a run split across two calls counts
    twice). ``ignored``: valid frames of a type the driver does not decode.
    """

    checksum_errors: int = 0
    resyncs: int = 0
    ignored: int = 0


@dataclass(frozen=True)
class ImuProtocol:
    """One byte protocol as the reader and the simulator see it.

    ``attitude(frame)`` gives the sensor-frame attitude a frame carries, or None for
    frames without one (WitMotion acceleration and gyro frames).
    """

    name: str
    baud_rates: tuple[int, ...]
    parse: Callable[[bytes], tuple[Sequence[Any], bytes, ParseStats]]
    attitude: Callable[[Any], Euler | None]
