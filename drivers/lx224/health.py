"""Per-servo health and per-bus counters of the LX-224HV driver, as status values.

The control tick never raises for a device fault; the service's fault policy reads these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class ServoHealth:
    """One servo as the driver last saw it.

    ``last_seen``, ``voltage_mv`` and ``temperature_c`` are NaN until first read;
    ``last_seen`` is on the caller's clock (the ``now`` passed in, seconds). ``responding``
    is False until the first reply and after ``miss_limit`` consecutive missed replies; a
    reply that comes after its timeout (``late_replies``) is used, but does not count as
    answering. ``unanswered_since`` is when the reply to the oldest read missed since the
    latest reply was due (NaN if none was missed), on the same clock. ``third_last_seen`` is
    when the third-latest reply came (NaN before three): a servo answering three times while
    another's request goes unanswered proves the device side, not the host, skipped it.
    """

    servo_id: int
    name: str
    responding: bool
    replies: int
    replies_missed: int
    late_replies: int
    consecutive_missed: int
    checksum_errors: int
    last_seen: float
    unanswered_since: float
    third_last_seen: float
    voltage_mv: float
    temperature_c: float
    over_temperature: bool
    voltage_out_of_range: bool


@dataclass
class BusStats:
    """Counters of one bus since it was opened (a copy is handed out)."""

    ticks: int = 0
    batches_sent: int = 0
    batches_superseded: int = 0
    batches_deferred: int = 0
    reads_sent: int = 0
    replies: int = 0
    replies_missed: int = 0
    late_replies: int = 0
    checksum_errors: int = 0
    echo_frames: int = 0
    foreign_frames: int = 0
    invalid_positions: int = 0
    discarded_bytes: int = 0
    bytes_sent: int = 0

    def copy(self) -> BusStats:
        return BusStats(**{f.name: getattr(self, f.name) for f in fields(self)})


class HealthTracker:
    """Arrays of per-servo counters, indexed in servo order."""

    def __init__(
        self,
        ids: tuple[int, ...],
        names: tuple[str, ...],
        miss_limit: int,
        vin_range_mv: tuple[float, float],
        max_temperature_c: float,
    ) -> None:
        n = len(ids)
        self.ids = ids
        self.names = names
        self.miss_limit = miss_limit
        self.vin_range_mv = vin_range_mv
        self.max_temperature_c = max_temperature_c
        self.replies = np.zeros(n, dtype=np.int64)
        self.missed = np.zeros(n, dtype=np.int64)
        self.late = np.zeros(n, dtype=np.int64)
        self.consecutive = np.zeros(n, dtype=np.int64)
        self.checksum_errors = np.zeros(n, dtype=np.int64)
        self.last_seen = np.full(n, np.nan)
        self.second_last_seen = np.full(n, np.nan)
        self.third_last_seen = np.full(n, np.nan)
        self.unanswered_since = np.full(n, np.nan)
        self.vin_mv = np.full(n, np.nan)
        self.temperature_c = np.full(n, np.nan)
        self.transport_failed = False

    def seen(self, index: int, now: float, in_time: bool) -> None:
        self.replies[index] += 1
        self.third_last_seen[index] = self.second_last_seen[index]
        self.second_last_seen[index] = self.last_seen[index]
        self.last_seen[index] = now
        self.unanswered_since[index] = np.nan
        if in_time:
            self.consecutive[index] = 0
        else:
            self.late[index] += 1

    def miss(self, index: int, asked: float) -> int:
        """Count a missed reply, due at ``asked``; returns the servo's consecutive misses."""
        if np.isnan(self.unanswered_since[index]):
            self.unanswered_since[index] = asked
        self.missed[index] += 1
        self.consecutive[index] += 1
        return int(self.consecutive[index])

    def snapshot(self) -> tuple[ServoHealth, ...]:
        lo, hi = self.vin_range_mv
        out = []
        for i, servo_id in enumerate(self.ids):
            vin = float(self.vin_mv[i])
            temp = float(self.temperature_c[i])
            out.append(
                ServoHealth(
                    servo_id=servo_id,
                    name=self.names[i],
                    responding=bool(
                        not self.transport_failed
                        and self.replies[i] > 0
                        and self.consecutive[i] < self.miss_limit
                    ),
                    replies=int(self.replies[i]),
                    replies_missed=int(self.missed[i]),
                    late_replies=int(self.late[i]),
                    consecutive_missed=int(self.consecutive[i]),
                    checksum_errors=int(self.checksum_errors[i]),
                    last_seen=float(self.last_seen[i]),
                    unanswered_since=float(self.unanswered_since[i]),
                    third_last_seen=float(self.third_last_seen[i]),
                    voltage_mv=vin,
                    temperature_c=temp,
                    over_temperature=not math.isnan(temp) and temp >= self.max_temperature_c,
                    voltage_out_of_range=not math.isnan(vin) and not lo <= vin <= hi,
                )
            )
        return tuple(out)
