"""Benchmark of full-scale feedback-gain tuning (issue 8): wall time of Table III's DE.

    python benchmarks/bench_tuning.py [--quick] [--robot R] [--gait G]

Runs :func:`calibration.tuning.tune` as ``gaitd tune`` does — G = 70 generations of
N = 30 individuals (Table III), 10 s episodes, the whole population one batch per
generation in the MuJoCo twin — and prints per generation wall time (median, p99), the
total against the 10-minute target on the 2-core development machine, the simulated
robot-seconds per wall second and per CPU second, and the fitness it reached (Fig. 16:
the paper's walk rises from ≤ 76 to > 80 in its units). The 1-minute load average is
printed beside the wall figures: other work on the machine slows them.

Then robust tuning's executors (issue 15): one generation's episodes — N individuals in
every scenario of the robot's ``robust`` set — timed on the local executor and on a local
Ray with 1 and with 2 workers (episodes/s, median of the timed generations; Ray's start is
not timed), whether the three agree bit for bit, Ray's overhead per task (a no-op actor
call's round trip, median and p99 of 200), and a projection for a cluster of n × 8-core
nodes from the measured cost of an episode on one Ray worker: a generation is
S·⌈N/K⌉ tasks of K episodes (K = ``calibration.cluster.CHUNK``), run in waves of 8n,
each wave one task's time plus the overhead; a robust Table III tune (G = 70, N = 30,
10 s episodes) scales that by the episode length. The projection ignores network
transfer (a task carries K × 3 gains) and assumes the nodes are as fast as this
machine's cores and that an episode's cost grows with its length.

``--quick`` runs G = 2, N = 6, 1 s episodes, and the executors on N = 6, two scenarios,
0.5 s episodes (for the test that keeps this script working). ``--part`` runs one table.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Sequence

import numpy as np

from calibration.cluster import CHUNK, RayExecutor, ray_executor
from calibration.de import Generation
from calibration.episode import Robot
from calibration.scenarios import Scenario, load_scenarios, shipped_scenarios_path
from calibration.tuning import BOUNDS, EpisodeSpec, ExecutorFactory, LocalExecutor, tune

TARGET_S = 600.0  # issue 8: full tuning ≤ 10 minutes on 2 cores


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="G = 2, N = 6, 1 s episodes")
    parser.add_argument("--robot", default="quadruped", choices=("quadruped", "hexapod"))
    parser.add_argument("--gait", default=None, help="default walk (quadruped) / tripod")
    parser.add_argument("--part", choices=("all", "de", "executors"), default="all",
                        help="which table (default both)")
    args = parser.parse_args(argv)
    gait = args.gait or ("walk" if args.robot == "quadruped" else "tripod")
    if args.part in ("all", "de"):
        de_table(args.robot, gait, args.quick)
    if args.part in ("all", "executors"):
        executor_table(args.robot, gait, args.quick)
    return 0


def de_table(robot: Robot, gait: str, quick: bool) -> None:
    """Table III's DE on the local executor (module docstring)."""
    generations, population, episode = (2, 6, 1.0) if quick else (70, 30, 10.0)
    stamps: list[float] = []

    def tick(_: Generation) -> None:
        stamps.append(time.perf_counter())

    cpu0, load0 = time.process_time(), os.getloadavg()[0]
    start = time.perf_counter()
    result = tune(robot, gait, generations=generations, population=population,
                  episode=episode, seed=0, on_generation=tick)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    per_gen = np.diff([start, *stamps])
    robot_s = result.de.evaluations * episode
    print(f"DE tuning of {robot} {gait}: G = {generations}, N = {population}, "
          f"{episode:g} s episodes, {result.de.evaluations} episodes "
          f"({robot_s:g} robot-seconds); load average {load0:.1f} → {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} CPUs")
    print(f"{'measure':<34} {'median':>9} {'p99':>9} {'total':>9} {'target':>9} {'ratio':>7}")
    print(f"{'wall per generation [s]':<34} {np.median(per_gen):>9.2f} "
          f"{np.percentile(per_gen, 99):>9.2f} {'':>9} {'':>9} {'':>7}")
    if quick:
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


def _generations(factory: ExecutorFactory, spec: EpisodeSpec, populations: list[np.ndarray]
                 ) -> tuple[list[float], list[np.ndarray], list[float]]:
    """Wall time [s] and result of each population's evaluation, and (Ray) the no-op
    round trips."""
    walls, results, trips = [], [], []
    with factory(spec) as executor:
        for x in populations:
            start = time.perf_counter()
            results.append(executor.evaluate(x))
            walls.append(time.perf_counter() - start)
        if isinstance(executor, RayExecutor):
            trips = executor.round_trips(200)
    return walls, results, trips


def executor_table(robot: Robot, gait: str, quick: bool) -> None:
    """Robust tuning's executors and the cluster projection (module docstring)."""
    population, episode, timed = (6, 0.5, 1) if quick else (30, 1.0, 2)
    scenarios: tuple[Scenario, ...] = load_scenarios(shipped_scenarios_path(robot))
    if quick:
        scenarios = scenarios[:1] + tuple(s for s in scenarios if s.terrain == "rough")[:1]
    spec = EpisodeSpec(robot, gait, episode, 0, scenarios)
    rng = np.random.default_rng(0)
    box = np.asarray(BOUNDS)
    populations = [rng.random((population, 3)) * (box[:, 1] - box[:, 0]) + box[:, 0]
                   for _ in range(timed)]
    per_generation = population * len(scenarios)
    print(f"\nRobust tuning executors, {robot} {gait}: N = {population} in {len(scenarios)} "
          f"scenarios = {per_generation} episodes of {episode:g} s per generation, "
          f"{timed} generation(s) timed, {CHUNK} individuals per Ray task; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"{'executor':<34} {'episodes/s':>11} {'s/gen':>8} {'vs local':>9} "
          f"{'identical':>10}")
    rows: dict[str, tuple[float, list[np.ndarray]]] = {}
    trips: list[float] = []
    for name, factory in (("local (in-process batch)", LocalExecutor),
                          ("ray, 1 worker", ray_executor(workers=1)),
                          ("ray, 2 workers", ray_executor(workers=2))):
        walls, results, measured = _generations(factory, spec, populations)
        trips = trips or measured
        wall = float(np.median(walls))
        rows[name] = (wall, results)
        local_wall, local_results = rows["local (in-process batch)"]
        same = all(np.array_equal(a, b) for a, b in zip(results, local_results, strict=True))
        print(f"{name:<34} {per_generation / wall:>11.2f} {wall:>8.2f} "
              f"{local_wall / wall:>9.2f} {'yes' if same else 'NO':>10}")
    overhead = float(np.median(trips))
    print(f"{'Ray overhead per task [ms]':<34} median {1e3 * overhead:.2f}, p99 "
          f"{1e3 * float(np.percentile(trips, 99)):.2f} (no-op actor call, 200 in a row)")
    cost = rows["ray, 1 worker"][0] / per_generation  # [s] one episode on one worker
    full_episodes = 30 * len(scenarios)
    full_units = len(scenarios) * math.ceil(30 / CHUNK)
    full_cost = cost * 10.0 / episode
    print(f"projection from {1e3 * cost:.0f} ms per {episode:g} s episode on one worker "
          f"({full_cost:.2f} s per 10 s episode); robust Table III tune: G = 70, N = 30, "
          f"{len(scenarios)} scenarios, 10 s episodes, {full_units} tasks per generation")
    print(f"{'cluster':<20} {'workers':>8} {'10 s episodes/s':>16} {'robust tune [min]':>18} "
          f"{'vs 1 worker':>12}")
    task = CHUNK * full_cost + overhead
    serial = 71 * full_units * task / 60.0
    for workers, label in [(1, "1 worker"), *((8 * n, f"{n} x 8-core") for n in (1, 2, 4, 8))]:
        generation = math.ceil(full_units / workers) * task
        minutes = 71 * generation / 60.0
        print(f"{label:<20} {workers:>8} {full_episodes / generation:>16.1f} "
              f"{minutes:>18.1f} {serial / minutes:>12.1f}")
    print(f"(a generation is {full_units} tasks: beyond {full_units} workers a robust tune "
          f"gets no faster; a larger N or more scenarios would use more)")


if __name__ == "__main__":
    raise SystemExit(main())
