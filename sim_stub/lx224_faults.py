"""Faults a simulated LX-224HV bus can be told to show (``SimServoBus.inject``).

Per-servo faults address the servo by its ID at the moment they are injected; they stay
with that servo (a later ID change does not move them) until ``clear_faults()``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Absent:
    """The servo is off the bus from now on: it hears nothing and answers nothing."""

    servo_id: int


@dataclass(frozen=True)
class Silent:
    """The servo still obeys commands but never answers (a broken reply line)."""

    servo_id: int


@dataclass(frozen=True)
class DropReplies:
    """Each reply of the servo is lost with ``probability`` (0–1)."""

    servo_id: int
    probability: float


@dataclass(frozen=True)
class DelayReplies:
    """The servo answers ``delay_s`` seconds later than its normal latency."""

    servo_id: int
    delay_s: float


@dataclass(frozen=True)
class BadChecksum:
    """Each reply of the servo carries a wrong checksum with ``probability`` (0–1)."""

    servo_id: int
    probability: float = 1.0


@dataclass(frozen=True)
class StrayBytes:
    """``data`` appears on the host's receive line now, as line noise would."""

    data: bytes


@dataclass(frozen=True)
class Echo:
    """The adapter echoes every byte the host sends back to the host (or stops doing so)."""

    enabled: bool = True


Fault = Absent | Silent | DropReplies | DelayReplies | BadChecksum | StrayBytes | Echo
