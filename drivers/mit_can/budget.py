"""Start-up bus budget: does each CAN bus carry its motors at the loop rate (docs/ref/mit-can.md §4)

Every tick each motor gets one 8-byte command and sends one reply, both with 11-bit IDs.
A frame with n data bytes takes, worst case (maximal bit stuffing, interframe space
included), ``47 + 8n + ⌊(34 + 8n − 1)/4⌋`` bit times: 135 for 8 bytes, 115 for 6 (Davis et
al., Real-Time Systems 2007). The check refuses any bus whose worst-case load exceeds
``max_load`` of its bit rate; the default 0.75 leaves room for retransmissions and for
the host's jitter, the practical ceiling the reference measured.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from drivers.mit_can.codec import COMMAND_LENGTH, REPLY_LENGTHS

DEFAULT_MAX_LOAD = 0.75


def frame_bits(data_bytes: int) -> int:
    """Worst-case length [bit times] of a standard-ID data frame with ``data_bytes`` bytes."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"a classic CAN frame has 0–8 data bytes, got {data_bytes}")
    return 47 + 8 * data_bytes + (34 + 8 * data_bytes - 1) // 4


@dataclass(frozen=True)
class BusLoad:
    """One bus at the loop rate: frames/s, bit/s (worst case) and load (fraction)."""

    bus: str
    motors: int
    frames_per_s: float
    bits_per_s: float
    bitrate: int
    load: float


@dataclass(frozen=True)
class BudgetReport:
    """Every bus's load at ``rate_hz``; produced only when all fit under ``max_load``."""

    rate_hz: float
    max_load: float
    buses: tuple[BusLoad, ...]

    def __str__(self) -> str:
        lines = [f"CAN bus budget at {self.rate_hz:g} Hz (limit {self.max_load:.0%}):"]
        lines += [
            f"  {b.bus}: {b.motors} motors, {b.frames_per_s:,.0f} frames/s, "
            f"{b.bits_per_s:,.0f} bit/s of {b.bitrate:,} ({b.load:.1%})"
            for b in self.buses
        ]
        return "\n".join(lines)


def check_bus_budget(
    buses: Mapping[str, int],
    rate_hz: float,
    bitrate: int = 1_000_000,
    reply_length: int = 8,
    max_load: float = DEFAULT_MAX_LOAD,
) -> BudgetReport:
    """Worst-case load of each bus (name → motor count) at ``rate_hz`` [Hz].

    ``bitrate`` [bit/s] applies to every bus; ``reply_length`` is the motors' reply size
    (6 or 8 bytes). Raises ``ValueError`` naming every overbooked bus with its numbers.
    """
    if not buses:
        raise ValueError("no CAN buses to check")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    if bitrate <= 0:
        raise ValueError(f"bitrate must be > 0, got {bitrate!r}")
    if reply_length not in REPLY_LENGTHS:
        raise ValueError(f"reply_length must be 6 or 8, got {reply_length!r}")
    if not 0 < max_load <= 1:
        raise ValueError(f"max_load must be in (0, 1], got {max_load!r}")
    per_motor = frame_bits(COMMAND_LENGTH) + frame_bits(reply_length)
    loads = []
    for name, motors in buses.items():
        if isinstance(motors, bool) or not isinstance(motors, int) or motors < 0:
            raise ValueError(f"bus {name!r}: motor count must be an integer >= 0, got {motors!r}")
        bits = motors * per_motor * rate_hz
        loads.append(BusLoad(name, motors, 2 * motors * rate_hz, bits, bitrate, bits / bitrate))
    over = [b for b in loads if b.load > max_load]
    if over:
        detail = "; ".join(
            f"bus {b.bus!r}: {b.motors} motors at {rate_hz:g} Hz need {b.frames_per_s:,.0f} "
            f"frames/s = {b.bits_per_s:,.0f} bit/s worst case, {b.load:.0%} of "
            f"{b.bitrate:,} bit/s"
            for b in over
        )
        raise ValueError(
            f"CAN bus overbooked (limit {max_load:.0%} load): {detail}. Split the motors "
            "over more buses or lower the loop rate."
        )
    return BudgetReport(rate_hz=rate_hz, max_load=max_load, buses=tuple(loads))
