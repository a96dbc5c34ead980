"""The machine's floor: a bare deadline loop doing no work (issue 5, "Benchmark").

Runs :class:`~firmware_host.clock.DeadlineClock` at 100, 250 and 500 Hz with nothing in the
tick and prints lateness (wake time − deadline) p50 / p99 / max, overruns, and p99 as a
fraction of the period. Whatever the service adds on top of these figures is its own cost.

    python benchmarks/bench_loop_floor.py            # 10 s per rate
    python benchmarks/bench_loop_floor.py --quick    # 0.5 s per rate
    python benchmarks/bench_loop_floor.py --priority 80   # SCHED_FIFO, mlockall, gc.freeze

The service benchmark prints the floor beside its own rows in the same run::

    from bench_loop_floor import measure_floor, table
    rows = [("floor", hz, measure_floor(hz, 60.0)) for hz in (100, 250, 500)]
    print(table(rows + service_rows))
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

from firmware_host.clock import DeadlineClock, LoopSnapshot, LoopStats
from firmware_host.realtime import apply_realtime

RATES_HZ = (100.0, 250.0, 500.0)


def measure_floor(rate_hz: float, duration_s: float) -> LoopSnapshot:
    """Run a no-work deadline loop on the calling thread; its whole-run statistics.

    Args:
        rate_hz: tick rate, Hz.
        duration_s: how long to run, s.
    """
    period_s = 1.0 / rate_hz
    clock = DeadlineClock(period_s)
    stats = LoopStats(period_s)
    first = clock.wait()
    stats.record(first, 0)
    end_ns = first.wake_ns + round(duration_s * 1e9)
    while True:
        timing = clock.wait()
        stats.record(timing, time.monotonic_ns() - timing.wake_ns)
        if timing.wake_ns >= end_ns:
            return stats.summary()


def table(rows: Sequence[tuple[str, float, LoopSnapshot]]) -> str:
    """Format ``(label, rate_hz, snapshot)`` rows: lateness figures in µs, p99 / period."""
    lines = [
        f"{'loop':<12} {'rate Hz':>7} {'ticks':>7} {'p50 µs':>8} {'p99 µs':>8} "
        f"{'max µs':>9} {'overruns':>8} {'p99/period':>10}",
    ]
    for label, rate_hz, s in rows:
        ratio = s.lateness_p99_us / (1e6 / rate_hz)
        lines.append(
            f"{label:<12} {rate_hz:>7.0f} {s.ticks:>7d} {s.lateness_p50_us:>8.0f} "
            f"{s.lateness_p99_us:>8.0f} {s.lateness_max_us:>9.0f} {s.overruns:>8d} "
            f"{ratio:>10.3f}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.5 s per rate (for tests)")
    parser.add_argument(
        "--priority", type=int, default=None,
        help="apply SCHED_FIFO at this priority, mlockall and gc.freeze first",
    )
    args = parser.parse_args(argv)
    duration_s = 0.5 if args.quick else 10.0
    label = "bare"
    if args.priority is not None:
        report = apply_realtime(args.priority, lock_memory=True, freeze_gc=True)
        if report.warning:
            print(report.warning)
        label = f"bare FIFO {report.priority}" if report.priority else label
    print(f"deadline loop doing no work, {duration_s:g} s per rate; lateness = wake − deadline")
    print(table([(label, hz, measure_floor(hz, duration_s)) for hz in RATES_HZ]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
