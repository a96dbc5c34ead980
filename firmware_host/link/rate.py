"""Rate limits of the link: a token bucket for commands, a period gate per telemetry stream.

Both are plain arithmetic on times the caller passes in (seconds on one monotonic clock),
so the control loop decides what "now" is and the tests can drive them exactly.
"""

from __future__ import annotations

import math


class TokenBucket:
    """At most ``burst`` commands at once and ``rate`` per second sustained (issue 6).

    The bucket starts full. :meth:`take` spends one token if there is one.
    """

    def __init__(self, rate: float, burst: int) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"command rate must be a positive number of commands/s, got {rate}")
        if burst < 1:
            raise ValueError(f"command burst must be at least 1, got {burst}")
        self.rate = rate
        self.burst = burst
        self._tokens = float(burst)
        self._last: float | None = None

    def take(self, now: float) -> bool:
        """Spend one token at time ``now`` (s); ``False`` if the bucket is empty."""
        if self._last is None:
            self._last = now
        elif now > self._last:
            self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
            self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


EARLY_S = 0.001
"""How early (s) an event may come and still count as on time; below a tick at ≤ 500 Hz."""


class PeriodGate:
    """Lets an event through at most ``rate`` times per second; ``rate`` 0 means never.

    Deadlines advance by whole periods from the first call, so a stream published from a
    250 Hz loop at 50 Hz really runs at 50 Hz (every 5th tick), not at "period + jitter";
    an event up to :data:`EARLY_S` (or a tenth of a period) early counts as on time, so
    tick jitter does not push it to the next tick. Streams whose periods are multiples of
    each other thus fall on the same ticks, which
    is cheaper than spreading them: on the 2-vCPU development VM the first put after an
    idle period costs ~30 µs of CPU (waking Zenoh's transmit task), a put right after
    another ~1 µs.
    """

    def __init__(self, rate: float) -> None:
        if not (math.isfinite(rate) and rate >= 0):
            raise ValueError(f"rate must be a finite number of Hz ≥ 0, got {rate}")
        self.rate = rate
        self._period = 1.0 / rate if rate > 0 else math.inf
        self._early = min(EARLY_S, 0.1 * self._period)
        self._next: float | None = None

    def due(self, now: float) -> bool:
        """Whether an event at ``now`` (s) would pass; does not consume it."""
        if self.rate <= 0:
            return False
        if self._next is None:
            self._next = now
        return now >= self._next - self._early

    @property
    def next_due(self) -> float:
        """The earliest time (s) at which :meth:`due` is True: -inf before the first event,
        inf for a gate that never opens."""
        if self.rate <= 0:
            return math.inf
        return -math.inf if self._next is None else self._next - self._early

    def take(self, now: float) -> bool:
        """Let the event at ``now`` (s) pass if due, and schedule the next one."""
        if not self.due(now):
            return False
        assert self._next is not None
        if now - self._next >= self._period:
            self._next = now + self._period  # after a gap: restart the grid, no burst
        else:
            self._next += self._period
        return True
