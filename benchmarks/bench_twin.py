"""Benchmark of the MuJoCo twin (issue 8): how much faster than real time it runs.

    python benchmarks/bench_twin.py [--quick]

Prints one table per question, each robot in its shipped gait:

1. the twin as the service's body (``gaitd sim --physics``): :class:`TwinPlant` called
   at the world's 500 Hz plant rate (one 2 ms physics step a call) with the controller's
   joint targets — the hexapod's as servo targets (``step``), the quadruped's as its MIT
   motors' law (``drive``, kp 2000, kd 35) — time per call (median, p99) and simulated
   seconds per wall second of plant work;
2. the twin in lock-step with the controller, B = 1 (what one closed-loop episode does,
   the IMU's timing in the loop, :class:`calibration.sensing.SensedTwins`):
   per control tick, controller + physics, at the description's rate (hexapod 50 Hz,
   quadruped 250 Hz);
3. the batched episode runner :func:`calibration.episode.run_episodes` with B = 30 (the
   paper's population, Table III) for 10 s episodes, and the same batch stepped on 1 and on
   2 threads (MuJoCo's batch steps the rows in C with the GIL released);
4. the full-scale tuning estimate: (G + 1) · N episodes of 10 s (initial population and
   G = 70 generations of N = 30, Table III), from the measured wall time of one B = 30
   batch, and from its CPU time shared by 2 idle cores.

Targets (issue 8): ≥ 10× real time for the hexapod; full tuning ≤ 10 minutes on 2 cores.
Wall figures depend on what else runs on the machine; the 1-minute load average is printed
beside them. ``--quick`` shortens every run (episodes of 0.5 s, estimates scaled up).
"""

from __future__ import annotations

import os

# Measure what gaitd tune runs: one BLAS thread, as firmware_host/cli.py sets it (BLAS
# workers spinning for cores would compete with MuJoCo's batch threads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from typing import Literal

import numpy as np

from calibration.episode import CONTROL_RATE_HZ, layout_of, run_episodes, twin_of
from calibration.sensing import SHIPPED_IMU, SensedTwins
from controllers.gaits import gaits_for
from controllers.locomotion import FeedbackGains, GaitCommand, Locomotion
from sim_stub.geometry import QUADRUPED_PD
from sim_stub.plant import JointDrives
from sim_stub.twin.batch import TwinBatch
from sim_stub.twin.model import TIMESTEP
from sim_stub.twin.plant import TwinPlant

Robot = Literal["hexapod", "quadruped"]
ROBOTS: tuple[Robot, ...] = ("hexapod", "quadruped")
GAIT: dict[Robot, str] = {"hexapod": "tripod", "quadruped": "walk"}
PLANT_RATE_HZ = 500.0  # firmware_host.simulation.world_spec, the physics world's
TARGET_SPEED = {"hexapod": 10.0}  # × real time
TARGET_TUNING_MIN = 10.0
GENERATIONS, POPULATION, EPISODE_S = 70, 30, 10.0


def _plant_row(robot: Robot, seconds: float) -> tuple[np.ndarray, float]:
    """Per-call wall times [µs] of the world's plant call at its rate; simulated seconds."""
    layout = layout_of(robot)
    plant = TwinPlant(twin_of(robot, layout))
    loco = Locomotion(layout, gaits_for(layout), gait=GAIT[robot])
    dt = 1.0 / PLANT_RATE_HZ
    command = GaitCommand(GAIT[robot])
    n = round(seconds * PLANT_RATE_HZ)
    outs = [loco.step(dt, command, None) for _ in range(n)]
    plant.place(outs[0].position[0])
    kp, kd, zero = (np.full(outs[0].position.shape[1], v)
                    for v in (QUADRUPED_PD.kp, QUADRUPED_PD.kd, 0.0))
    times = np.empty(n)
    for k, out in enumerate(outs):
        t0 = time.perf_counter()
        if robot == "quadruped":
            plant.drive(dt, JointDrives(out.position[0], out.velocity[0], kp, kd, zero))
        else:
            plant.step(dt, out.position[0])
        times[k] = time.perf_counter() - t0
    return times * 1e6, plant.time


def _lockstep(robot: Robot, batch: int, seconds: float,
              threads: int | None) -> tuple[np.ndarray, float, float]:
    """Per-tick wall times [µs] of controller + twin for ``batch`` rows; wall and CPU [s]."""
    layout = layout_of(robot)
    rng = np.random.default_rng(0)
    gains = FeedbackGains(*rng.uniform(0.0, 1.0, (3, batch))) if batch > 1 else None
    loco = Locomotion(layout, gaits_for(layout), batch=batch, gains=gains, gait=GAIT[robot])
    sims = TwinBatch(twin_of(robot, layout), batch, threads=threads)
    rate = CONTROL_RATE_HZ[robot]
    loop = SensedTwins(sims, SHIPPED_IMU[robot], rate)
    sims.reset(loco.stand_pose())
    loop.start()
    dt = 1.0 / rate
    command = GaitCommand(GAIT[robot])
    n = round(seconds * rate)
    times = np.empty(n)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(n):
        t0 = time.perf_counter()
        targets = loco.step(dt, command, loop.attitude_seen)
        loop.tick(targets.position, targets.velocity)
        times[k] = time.perf_counter() - t0
    return times * 1e6, time.perf_counter() - wall0, time.process_time() - cpu0


def _runner(robot: Robot, batch: int, seconds: float) -> tuple[float, float, int]:
    """Wall and CPU time [s] of one run_episodes call, and how many rows fell."""
    rng = np.random.default_rng(1)
    gains = FeedbackGains(*rng.uniform(0.0, 1.0, (3, batch)))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = run_episodes(robot, GAIT[robot], gains, batch, seconds)
    return time.perf_counter() - wall0, time.process_time() - cpu0, int(result.fell.sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs (for the test)")
    args = parser.parse_args()
    single_s = 1.0 if args.quick else 10.0
    episode_s = 0.5 if args.quick else EPISODE_S
    cpus = os.cpu_count() or 1
    print(f"MuJoCo twin benchmark; {cpus} CPUs, load average {os.getloadavg()[0]:.1f} "
          f"at the start; physics step {TIMESTEP * 1e3:g} ms")
    print()
    print(f"{'twin speed (B = 1)':<44} {'calls':>6} {'median µs':>10} {'p99 µs':>8} "
          f"{'sim s/wall s':>12} {'target':>7}")
    for robot in ROBOTS:
        calls, sim_s = _plant_row(robot, single_s)
        speed = sim_s / (calls.sum() / 1e6)
        target = TARGET_SPEED.get(robot)
        print(f"{robot + ' ' + GAIT[robot] + ', service body @500 Hz':<44} {len(calls):>6} "
              f"{np.median(calls):>10.0f} {np.percentile(calls, 99):>8.0f} {speed:>11.1f}×"
              f" {f'{target:g}×' if target else '—':>7}")
        ticks, wall, _ = _lockstep(robot, 1, single_s, threads=1)
        rate = CONTROL_RATE_HZ[robot]
        speed = single_s / wall
        print(f"{robot + ' lock-step with controller @' + f'{rate:g} Hz':<44} {len(ticks):>6} "
              f"{np.median(ticks):>10.0f} {np.percentile(ticks, 99):>8.0f} {speed:>11.1f}×"
              f" {f'{target:g}×' if target else '—':>7}")
    print()
    print(f"{'batched runner, B = 30, ' + f'{episode_s:g} s episodes':<44} {'wall s':>7} "
          f"{'CPU s':>7} {'sim s/wall s':>12} {'ms/episode':>10} {'fell':>5}")
    batch_cost: dict[Robot, tuple[float, float]] = {}
    for robot in ROBOTS:
        wall, cpu, fell = _runner(robot, POPULATION, episode_s)
        batch_cost[robot] = (wall, cpu)
        print(f"{robot + ' ' + GAIT[robot] + ', run_episodes':<44} {wall:>7.2f} {cpu:>7.2f} "
              f"{POPULATION * episode_s / wall:>11.1f}× {wall / POPULATION * 1e3:>10.1f} "
              f"{fell:>5d}")
        for threads in (1, 2):
            ticks, wall, cpu = _lockstep(robot, POPULATION, episode_s, threads=threads)
            print(f"{'  same batch, ' + str(threads) + ' thread' + 's' * (threads > 1):<44} "
                  f"{wall:>7.2f} {cpu:>7.2f} {POPULATION * episode_s / wall:>11.1f}× "
                  f"{wall / POPULATION * 1e3:>10.1f} {'—':>5}  (tick median "
                  f"{np.median(ticks):.0f} µs, p99 {np.percentile(ticks, 99):.0f} µs)")
    print()
    scale = (GENERATIONS + 1) * EPISODE_S / episode_s
    print(f"full tuning estimate: (G + 1) × N = {GENERATIONS + 1} × {POPULATION} episodes of "
          f"{EPISODE_S:g} s" + (f" (scaled ×{EPISODE_S / episode_s:g} from "
                                 f"{episode_s:g} s)" if args.quick else ""))
    print(f"{'robot':<12} {'from wall':>10} {'from CPU / 2 cores':>19} {'target':>7} "
          f"{'wall / target':>13}")
    for robot, (wall, cpu) in batch_cost.items():
        minutes, ideal = wall * scale / 60.0, cpu * scale / 2.0 / 60.0
        print(f"{robot:<12} {minutes:>8.1f} m {ideal:>17.1f} m {TARGET_TUNING_MIN:>5g} m "
              f"{minutes / TARGET_TUNING_MIN:>13.2f}")
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
