"""Wire-time arithmetic of a half-duplex LX bus (docs/ref/lx224hv.md §5).

8N1 framing puts 10 bits on the wire per byte, so one byte lasts ``10 / baud`` seconds
(86.8 µs at 115200). A MOVE_TIME_WRITE is 10 bytes; a POS_READ request 6 bytes and its
reply 8. Reads are strictly one round trip at a time, so each costs its bytes plus the
servo's reply latency and the host's turnaround (``reply_latency``, measured per bus by
:class:`TurnaroundEstimate`); the tick's write batch costs one turnaround too (the host's
time from the tick to its first byte). A read is scheduled only when its reply is expected
to be in before the next tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

BITS_PER_BYTE = 10
MOVE_BYTES = 10
READ_REQUEST_BYTES = 6
READ_REPLY_BYTES = 8  # POS_READ and VIN_READ; TEMP_READ is 7


def byte_time(baud: int) -> float:
    """Seconds one byte occupies the wire at ``baud`` (8N1)."""
    return BITS_PER_BYTE / baud


@dataclass(frozen=True)
class RateReport:
    """What one bus sustains for ``n_servos`` at ``tick_period`` [s].

    - ``write_s``: wire time of all position writes of one tick.
    - ``read_s``: one read transaction including ``reply_latency``.
    - ``reads_per_tick``: reads that fit after the writes (0 when the writes do not fit).
    - ``position_rate_hz``: how often each servo's position is read (round-robin),
      ignoring the slots given to voltage/temperature.
    - ``max_tick_rate_hz``: the fastest tick that carries the writes alone.
    - ``full_cycle_rate_hz``: the fastest tick that carries the writes and a read of
      every servo, with this driver's latency allowance.
    - ``wire_limit_full_cycle_hz``: the same from byte counts alone (zero latency).
    """

    n_servos: int
    tick_period: float
    baud: int
    write_s: float
    read_s: float
    reads_per_tick: int
    position_rate_hz: float
    max_tick_rate_hz: float
    full_cycle_rate_hz: float
    wire_limit_full_cycle_hz: float

    @property
    def writes_fit(self) -> bool:
        """Whether all position writes fit in one tick."""
        return self.write_s <= self.tick_period


def sustainable_rate(
    n_servos: int, tick_period: float, baud: int, reply_latency: float
) -> RateReport:
    """The :class:`RateReport` for one bus; times in seconds, ``baud`` in bit/s."""
    if n_servos < 1 or tick_period <= 0 or baud <= 0:
        raise ValueError("need n_servos ≥ 1, tick_period > 0 and baud > 0")
    bt = byte_time(baud)
    write_s = n_servos * MOVE_BYTES * bt
    read_wire = (READ_REQUEST_BYTES + READ_REPLY_BYTES) * bt
    read_s = read_wire + reply_latency
    spare = tick_period - write_s - reply_latency
    reads = max(0, math.floor(spare / read_s + 1e-9))
    full = write_s + reply_latency + n_servos * read_s
    return RateReport(
        n_servos=n_servos,
        tick_period=tick_period,
        baud=baud,
        write_s=write_s,
        read_s=read_s,
        reads_per_tick=reads,
        position_rate_hz=reads / n_servos / tick_period,
        max_tick_rate_hz=1.0 / write_s,
        full_cycle_rate_hz=1.0 / full,
        wire_limit_full_cycle_hz=1.0 / (write_s + n_servos * read_wire),
    )


class TurnaroundEstimate:
    """A bus's measured turnaround per read [s]: the time the wire stands idle between a
    reply's last byte (as the byte counts date it) and the host's next request, i.e. the
    servo's latency, the adapter's and the host's delays together (docs/ref/lx224hv.md §3–§5).

    Smoothed as TCP smooths round-trip times (RFC 6298 §2: gains 1/8 and 1/4), starting
    from ``prior``. A sample is clipped to 0…``ceiling`` (a slower reply would have been
    declared missed) and to ``GROWTH`` × the larger of budget and prior, so that one stall
    of the host moves the estimate by a bounded step while a real change is followed
    within a few replies. ``budget`` = mean + ``DEVIATIONS`` × mean deviation is what a
    read is planned with: most reads turn around within it, so a tick planned for n reads
    gets them all without idling for the rare slow one.
    """

    DEVIATIONS = 2.0
    GROWTH = 4.0

    def __init__(self, prior: float, ceiling: float) -> None:
        if prior < 0 or ceiling <= 0:
            raise ValueError("need prior ≥ 0 and ceiling > 0")
        self.mean = prior
        self.deviation = 0.0
        self.samples = 0
        self._ceiling = ceiling
        self._prior = prior

    def add(self, sample: float) -> None:
        """Take one measured turnaround [s]."""
        s = min(max(sample, 0.0), self._ceiling, self.GROWTH * max(self.budget, self._prior))
        error = s - self.mean
        self.mean += error / 8
        self.deviation += (abs(error) - self.deviation) / 4
        self.samples += 1

    @property
    def budget(self) -> float:
        """Turnaround [s] to plan one read with."""
        return self.mean + self.DEVIATIONS * self.deviation
