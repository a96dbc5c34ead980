"""Loop lateness of the whole service on the simulated robots (issue 5, "Benchmark").

For each robot at 100, 250 and 500 Hz: run `gaitd sim` in-process (same loop, drivers and
transports; no network link) for the duration - stand-up, walking, walk-down - and print
lateness p50 / p99 / max, work time and overruns, beside a bare deadline loop doing no
work at the same rates in the same run (the machine's own floor). A rate the robot's buses
cannot carry (``gaitd check-config`` warns of it: the hexapod's 115200-baud buses write six
servos in 5.2 ms, so above 142 Hz no position read fits a tick and the lost-joint rule
e-stops it) is not run; the bench says why.

    python benchmarks/bench_service.py            # 60 s per row
    python benchmarks/bench_service.py --quick    # 2 s per row, 0.5 s ramps, own rates only
    python benchmarks/bench_service.py --rows zenoh --duration 20   # only the +zenoh rows
"""

from __future__ import annotations

import os

# Measure what the service runs: one BLAS thread, as firmware_host/cli.py sets it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
import socket
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_loop_floor import measure_floor, table

from firmware_host.budget import bus_budgets
from firmware_host.clock import LoopSnapshot
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import RobotDescription
from firmware_host.link.config import LinkOverrides
from firmware_host.runner import open_links, run_service
from firmware_host.service import walk_when_standing
from firmware_host.simulation import SimulatedRobot

RATES_HZ = (100.0, 250.0, 500.0)
QUICK_STANDUP_S = 0.5  # --quick's stand-up and rest ramps (the shipped 2 s would be most of a row)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _at(robot: str, rate_hz: float | None = None) -> RobotDescription:
    """The shipped description of ``robot``, at ``rate_hz`` (None: its own rate)."""
    description = load_description(shipped_description_path(robot))
    return description if rate_hz is None else replace(description, rate_hz=rate_hz)


def carried(robot: str, rates: Sequence[float]) -> tuple[list[float], list[str]]:
    """The ``rates`` [Hz] whose every tick the robot's buses carry, and for each other one
    why not (the bus budget's warning)."""
    run, skipped = [], []
    for hz in rates:
        warnings = [b.warning for b in bus_budgets(_at(robot, hz)) if b.warning]
        if warnings:
            skipped.append(f"{robot} {hz:g} Hz: not run, {'; '.join(warnings)}")
        else:
            run.append(hz)
    return run, skipped


def measure_service(
    robot: str,
    rate_hz: float,
    duration_s: float,
    *,
    record: Path | None = None,
    network: bool = False,
    standup_s: float | None = None,
) -> tuple[LoopSnapshot, str]:
    """One run of the service on ``robot``; ``record`` to an MCAP file, ``network`` with
    the Zenoh link and every telemetry stream at its default rate; ``standup_s``: the
    stand-up and rest ramps (None: the description's)."""
    description = _at(robot, rate_hz)
    if standup_s is not None:
        description = replace(description, standup_seconds=standup_s)
    links = open_links(
        description,
        network=network,
        record=None if record is None else str(record),
        overrides=LinkOverrides(listen=(f"tcp/127.0.0.1:{_free_port()}",)),
        echo_log=False,
    )
    with SimulatedRobot(description) as sim:
        summary = run_service(
            sim.description, links, duration=duration_s, script=walk_when_standing()
        )
    assert summary.loop is not None
    return summary.loop, "; ".join(summary.faults) or "none"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true",
        help="2 s per row instead of 60 s, stand-up and rest in 0.5 s, each robot at its own "
        "rate only",
    )
    parser.add_argument(
        "--rows",
        metavar="TEXT",
        help="run only the rows whose name contains TEXT (e.g. zenoh, record, sim, bare)",
    )
    parser.add_argument("--duration", type=float, help="seconds per row (default 60, quick 2)")
    args = parser.parse_args(argv)
    duration = args.duration or (2.0 if args.quick else 60.0)
    standup_s = QUICK_STANDUP_S if args.quick else None
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
    def chosen(name: str) -> bool:
        return args.rows is None or args.rows in name

    robots = ("hexapod", "quadruped")
    own = {robot: _at(robot).rate_hz for robot in robots}
    rates, record_rates, skipped = {}, {}, []
    for robot in robots:
        rates[robot], why = carried(robot, (own[robot],) if args.quick else RATES_HZ)
        skipped += why
        record_rates[robot], why = carried(
            robot, (own[robot],) if args.quick else (250.0, 500.0))
        skipped += [line for line in why if line not in skipped]
    rows: list[tuple[str, float, LoopSnapshot]] = []
    faults = []
    for hz in sorted({own[r] for r in robots} if args.quick else RATES_HZ):
        if chosen("bare loop"):
            rows.append(("bare loop", hz, measure_floor(hz, duration)))
    floor_rows = len(rows)
    for robot in robots:
        for hz in rates[robot]:
            if chosen(f"{robot} sim"):
                snapshot, fault = measure_service(robot, hz, duration, standup_s=standup_s)
                rows.append((f"{robot} sim", hz, snapshot))
                faults.append(f"{robot} {hz:g} Hz: faults {fault}")
    with tempfile.TemporaryDirectory() as scratch:
        for robot in robots:
            for hz in record_rates[robot]:
                if chosen(f"{robot} +record"):
                    snapshot, fault = measure_service(
                        robot, hz, duration / 2, record=Path(scratch) / f"{robot}{hz:g}.mcap",
                        standup_s=standup_s,
                    )
                    rows.append((f"{robot} +record", hz, snapshot))
                    faults.append(f"{robot} {hz:g} Hz recording: faults {fault}")
            if chosen(f"{robot} +zenoh"):
                snapshot, fault = measure_service(
                    robot, own[robot], duration / 2, network=True, standup_s=standup_s
                )
                rows.append((f"{robot} +zenoh", own[robot], snapshot))
                faults.append(f"{robot} {own[robot]:g} Hz telemetry on: faults {fault}")
    ramps = "the descriptions' ramps" if standup_s is None else f"{standup_s:g} s ramps"
    print(
        f"gaitd sim loop, {duration:g} s per row (stand-up, walk, walk-down; {ramps}); "
        "lateness = wake − deadline"
    )
    print(table(rows))
    print("work time (wake to end of tick) p50 / p99 / max µs:")
    for name, hz, s in rows[floor_rows:]:
        print(
            f"  {name:<14} {hz:5.0f} Hz  {s.work_p50_us:7.0f} {s.work_p99_us:7.0f} "
            f"{s.work_max_us:8.0f}"
        )
    print("\n".join(faults + skipped))
    return 0


if __name__ == "__main__":
    sys.exit(main())
