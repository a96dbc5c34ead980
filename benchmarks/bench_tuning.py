"""Benchmark of full-scale feedback-gain tuning (issue 8): wall time of Table III's DE.

    python benchmarks/bench_tuning.py [--quick] [--robot R] [--gait G]

Runs :func:`calibration.tuning.tune` as ``gaitd tune`` does — G = 70 generations of
N = 30 individuals (Table III), 10 s episodes, the whole population one batch per
generation in the MuJoCo twin — and prints per generation wall time (median, p99), the
total against the 10-minute target on the 2-core development machine, the simulated
robot-seconds per wall second and per CPU second, and the fitness it reached (Fig. 16:
the paper's walk rises from ≤ 76 to > 80 in its units). The 1-minute load average is
printed beside the wall figures: other work on the machine slows them.

``--quick`` runs G = 2, N = 6, 1 s episodes (for the test that keeps this script working).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Sequence

import numpy as np

from calibration.de import Generation
from calibration.tuning import tune

TARGET_S = 600.0  # issue 8: full tuning ≤ 10 minutes on 2 cores


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="G = 2, N = 6, 1 s episodes")
    parser.add_argument("--robot", default="quadruped", choices=("quadruped", "hexapod"))
    parser.add_argument("--gait", default=None, help="default walk (quadruped) / tripod")
    args = parser.parse_args(argv)
    gait = args.gait or ("walk" if args.robot == "quadruped" else "tripod")
    generations, population, episode = (2, 6, 1.0) if args.quick else (70, 30, 10.0)
    stamps: list[float] = []

    def tick(_: Generation) -> None:
        stamps.append(time.perf_counter())

    cpu0, load0 = time.process_time(), os.getloadavg()[0]
    start = time.perf_counter()
    result = tune(args.robot, gait, generations=generations, population=population,
                  episode=episode, seed=0, on_generation=tick)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    per_gen = np.diff([start, *stamps])
    robot_s = result.de.evaluations * episode
    print(f"DE tuning of {args.robot} {gait}: G = {generations}, N = {population}, "
          f"{episode:g} s episodes, {result.de.evaluations} episodes "
          f"({robot_s:g} robot-seconds); load average {load0:.1f} → {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} CPUs")
    print(f"{'measure':<34} {'median':>9} {'p99':>9} {'total':>9} {'target':>9} {'ratio':>7}")
    print(f"{'wall per generation [s]':<34} {np.median(per_gen):>9.2f} "
          f"{np.percentile(per_gen, 99):>9.2f} {'':>9} {'':>9} {'':>7}")
    if args.quick:
        print(f"{'wall, whole run [s]':<34} {'':>9} {'':>9} {wall:>9.1f} {'—':>9} {'—':>7}")
    else:
        print(f"{'wall, whole run [s]':<34} {'':>9} {'':>9} {wall:>9.1f} {TARGET_S:>9.0f} "
              f"{wall / TARGET_S:>7.2f}")
    print(f"{'CPU (this process, all threads) [s]':<34} {'':>9} {'':>9} {cpu:>9.1f} "
          f"{'':>9} {'':>7}")
    print(f"{'robot-seconds per wall second':<34} {'':>9} {'':>9} {robot_s / wall:>9.1f} "
          f"{'':>9} {'':>7}")
    print(f"{'robot-seconds per CPU second':<34} {'':>9} {'':>9} {robot_s / cpu:>9.1f} "
          f"{'':>9} {'':>7}")
    first, last = result.history[0], result.history[-1]
    print(f"fitness (Eq. 18, m/s): initial population best {first.best:.4f}, mean "
          f"{first.mean:.4f}, {first.failed} fell; final best {last.best:.4f}, mean "
          f"{last.mean:.4f}, {last.failed} fell")
    print(f"best gains: kp = {result.kp:.3f}, kr = {result.kr:.3f}, ky = {result.ky:.3f} "
          f"(Table IV for the walk: 0.62, 0.31, 0.16)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
