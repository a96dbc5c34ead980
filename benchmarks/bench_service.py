"""Loop lateness of the whole service on the simulated robots (issue 5, "Benchmark").

For each robot at 100, 250 and 500 Hz: run `gaitd sim` in-process (same loop, drivers and
transports; no network link) for the duration - stand-up, walking, walk-down - and print
lateness p50 / p99 / max, work time and overruns, beside a bare deadline loop doing no
work at the same rates in the same run (the machine's own floor).

    python benchmarks/bench_service.py            # 60 s per row
    python benchmarks/bench_service.py --quick    # 2 s per row
"""

from __future__ import annotations

import os

# Measure what the service runs: one BLAS thread, as firmware_host/cli.py sets it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_loop_floor import measure_floor, table

from firmware_host.clock import LoopSnapshot
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.runner import run_service
from firmware_host.service import walk_when_standing
from firmware_host.service_io import ServiceLinks
from firmware_host.simulation import SimulatedRobot

RATES_HZ = (100.0, 250.0, 500.0)


def measure_service(robot: str, rate_hz: float, duration_s: float) -> tuple[LoopSnapshot, str]:
    description = replace(load_description(shipped_description_path(robot)), rate_hz=rate_hz)
    links = ServiceLinks(echo_log=False)
    with SimulatedRobot(description) as sim:
        summary = run_service(
            sim.description, links, duration=duration_s, script=walk_when_standing()
        )
    assert summary.loop is not None
    return summary.loop, "; ".join(summary.faults) or "none"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 s per row instead of 60 s")
    args = parser.parse_args(argv)
    duration = 2.0 if args.quick else 60.0
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
    rows: list[tuple[str, float, LoopSnapshot]] = []
    faults = []
    for hz in RATES_HZ:
        rows.append(("bare loop", hz, measure_floor(hz, duration)))
    for robot in ("hexapod", "quadruped"):
        for hz in RATES_HZ:
            snapshot, fault = measure_service(robot, hz, duration)
            rows.append((f"{robot} sim", hz, snapshot))
            faults.append(f"{robot} {hz:g} Hz: faults {fault}")
    print(
        f"gaitd sim loop, {duration:g} s per row (stand-up, walk, walk-down); "
        "lateness = wake − deadline"
    )
    print(table(rows))
    print("work time (wake to end of tick) p50 / p99 / max µs:")
    for name, hz, s in rows[len(RATES_HZ) :]:
        print(
            f"  {name:<14} {hz:5.0f} Hz  {s.work_p50_us:7.0f} {s.work_p99_us:7.0f} "
            f"{s.work_max_us:8.0f}"
        )
    print("\n".join(faults))
    return 0


if __name__ == "__main__":
    sys.exit(main())
