"""`gaitd sim` on a busy host: how many runs end clean with CPU hogs running (issue 11 item 3).

Each run is the README's first command, ``gaitd sim`` (a subprocess, as a user starts it,
without the network link), for each shipped robot, while ``--hogs`` processes spin on the
CPU at normal priority. A run is clean when its summary line ends ``faults: none``; the
table gives the clean share and the loop lateness p99 of the runs, and every fault text,
so a "host too busy" e-stop (the devices starved) is told from a blamed device.
Target: every run clean with two hogs.

    python benchmarks/bench_busy_host.py            # 10 runs per robot, 12 s each, 2 hogs
    python benchmarks/bench_busy_host.py --quick    # 1 run per robot, 3 s
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ROBOTS = ("hexapod", "quadruped")
SUMMARY = re.compile(
    r"ticks (?P<ticks>\d+)  overruns (?P<overruns>\d+)  lateness p99 (?P<p99>\d+) µs .*"
    r"final mode (?P<mode>\w+)  faults: (?P<faults>.*?)(  distance .*)?$"
)


@dataclass(frozen=True)
class Run:
    robot: str
    exit_code: int
    p99_us: float
    faults: str  # "none" when clean; the summary's fault text, or why there was no summary


def sim_once(robot: str, duration: float) -> Run:
    """One ``gaitd sim`` run; its summary line parsed."""
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "sim", "--robot", robot,
         "--duration", f"{duration:g}", "--no-network"],
        capture_output=True, text=True, timeout=duration + 120, check=False,
    )
    for line in reversed(result.stdout.splitlines()):
        match = SUMMARY.match(line)
        if match:
            return Run(robot, result.returncode, float(match["p99"]), match["faults"])
    tail = (result.stderr.strip().splitlines() or ["no output"])[-1]
    why = f"no summary (exit {result.returncode}): {tail}"
    return Run(robot, result.returncode, float("nan"), why)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 run per robot, 3 s each")
    parser.add_argument("--runs", type=int, default=10, help="runs per robot (default 10)")
    parser.add_argument("--hogs", type=int, default=2, help="CPU hogs running (default 2)")
    args = parser.parse_args(argv)
    runs, duration = (1, 3.0) if args.quick else (args.runs, 12.0)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.hogs)]
    try:
        results = [sim_once(robot, duration) for robot in ROBOTS for _ in range(runs)]
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    print(f"gaitd sim with {args.hogs} CPU hogs, {runs} runs per robot, {duration:g} s each "
          "(target: every run clean)")
    print(f"{'robot':<10}{'runs':>5}{'clean':>6}{'clean/runs':>11}"
          f"{'p99 median µs':>15}{'p99 max µs':>12}")
    for robot in ROBOTS:
        mine = [r for r in results if r.robot == robot]
        clean = sum(r.faults == "none" and r.exit_code == 0 for r in mine)
        p99 = np.array([r.p99_us for r in mine])
        print(f"{robot:<10}{len(mine):>5}{clean:>6}{clean / len(mine):>11.0%}"
              f"{np.nanmedian(p99):>15.0f}{np.nanmax(p99):>12.0f}")
    for r in results:
        if r.faults != "none" or r.exit_code != 0:
            print(f"  {r.robot}: {r.faults}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
