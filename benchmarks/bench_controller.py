"""Benchmark of the controller core (issue 2): per-tick cost and the paper's 400-step run.

    python benchmarks/bench_controller.py [--quick]

Prints one table:
- the full locomotion pipeline (:class:`controllers.locomotion.Locomotion`) per tick for
  the quadruped (8 driven joints) and the hexapod (18), median and p99 over ≥ 100k ticks,
  batch B = 1 and B = 30 (cost per individual), at a fixed tick length and with a jittered
  one (a real clock's dt, as the service passes it);
- 400 steps of the bare GD-CPG network (Eq. 1–3, the paper's Fig. 4 experiment: about
  6 ms in MATLAB), step plus output;
- a straightforward explicit-Euler numpy implementation of Eq. 1 (as public Python CPG
  code does it) as the baseline: cost per step and error against a reference integration
  at dt = 50 ms, with the ratios to the exact stepping.

The garbage collector is frozen during timing, as the service does. The figures depend on
the machine and on what else runs on it; no target is asserted here.
"""

from __future__ import annotations

import os

# Measure what the service runs: one BLAS thread, as firmware_host/cli.py sets it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import gc
import platform
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from controllers.cpg import GDCPG
from controllers.gaits import QUADRUPED_GAITS, gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import Attitude, GaitCommand, Locomotion

WALK = QUADRUPED_GAITS["walk"]
N4 = 4
MU = WALK.mu / WALK.step_length  # 1/s
A = WALK.a / WALK.step_length  # 1/s
OMEGA = WALK.omega_per_second  # rad/s
LAGS = np.array([WALK.lag(leg) for leg in WALK.legs])


def _ticks(layout: RobotLayout, gait: str, batch: int, ticks: int, *, dt: float,
           jitter: float) -> np.ndarray:
    """Per-tick wall time [µs] of Locomotion.step (walking, attitude given)."""
    loco = Locomotion(layout, gaits_for(layout), batch=batch, gait=gait)
    command, attitude = GaitCommand(gait), Attitude(0.01, -0.02, 0.03)
    rng = np.random.default_rng(0)
    dts = dt + (rng.normal(0.0, jitter, ticks) if jitter else np.zeros(ticks))
    for _ in range(2000):  # settle the gait, warm the propagator cache
        loco.step(dt, command, attitude)
    for step in dts[:2000]:
        loco.step(float(step), command, attitude)
    out = np.empty(ticks)
    clock = time.perf_counter_ns
    for i, step in enumerate(dts.tolist()):
        start = clock()
        loco.step(step, command, attitude)
        out[i] = clock() - start
    return out / 1000.0


class EulerGDCPG:
    """Eq. 1 by explicit Euler, the way public Python GD-CPG code steps it (baseline)."""

    def __init__(self, n: int, mu: float, a: float) -> None:
        lap = np.zeros((n, n))
        band = np.zeros((n, n - 1))
        for i in range(n - 1):
            lap[i, i] -= 1
            lap[i + 1, i + 1] -= 1
            lap[i, i + 1] = lap[i + 1, i] = 1
            band[i, i], band[i + 1, i] = 1, -1
        self.A, self.B, self.a = mu * lap, mu * band, a
        self.phi, self.r, self.dr = np.zeros(n), np.zeros(n), np.zeros(n)
        self.c, self.dc = np.zeros(n), np.zeros(n)

    def step(self, dt: float, omega: float, amplitude: float, offset: float,
             theta: np.ndarray) -> np.ndarray:
        a, R, C = self.a, amplitude, offset  # noqa: N806 (the paper's names)
        self.phi = self.phi + dt * (omega + self.A @ self.phi + self.B @ theta)
        ddr = a * (a / 4 * (R - self.r) - self.dr)
        ddc = a * (a / 4 * (C - self.c) - self.dc)
        self.r, self.dr = self.r + dt * self.dr, self.dr + dt * ddr
        self.c, self.dc = self.c + dt * self.dc, self.dc + dt * ddc
        x: np.ndarray = self.c + self.r * np.sin(self.phi)
        return x


def _exact_network(phase0: np.ndarray) -> GDCPG:
    cpg = GDCPG(N4, MU, A, pattern_rate=A)
    cpg.set_targets(OMEGA, WALK.thigh, 0.0, LAGS)
    cpg.reset(phase0)  # pattern at rest: exactly Eq. 1
    assert np.allclose(cpg.pattern[0], np.diff(LAGS))
    return cpg


def _reference(phase0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """x(t) of Eq. 1 by a tight-tolerance ODE solver, (len(t), 4)."""
    euler = EulerGDCPG(N4, MU, A)
    theta = np.diff(LAGS)

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        phi, r, dr = z[:N4], z[N4:2 * N4], z[2 * N4:]
        return np.concatenate([OMEGA + euler.A @ phi + euler.B @ theta, dr,
                               A * (A / 4 * (WALK.thigh - r) - dr)])

    z0 = np.concatenate([phase0, np.zeros(2 * N4)])
    sol = solve_ivp(rhs, (0.0, t[-1]), z0, t_eval=t, method="DOP853", rtol=1e-12, atol=1e-13)
    phi, r = sol.y[:N4].T, sol.y[N4:2 * N4].T
    out: np.ndarray = r * np.sin(phi)
    return out


def _network_costs(repeats: int) -> tuple[float, float, float, float, float]:
    """400 steps at dt = 50 ms: exact step + output, exact step only, Euler [ms each];
    max error of the exact and the Euler outputs against the reference."""
    dt, steps = 0.05, 400
    # Within π of the preset's lags, so every integrator targets the same Θ̃ (not only
    # mod 2π): Euler and the reference take Θ̃ as given, the exact network as nearest.
    phase0 = -LAGS + np.random.default_rng(1).uniform(-1.0, 1.0, N4)
    theta = np.diff(LAGS)

    def exact_run() -> np.ndarray:
        cpg = _exact_network(phase0)
        xs = np.empty((steps, N4))
        for k in range(steps):
            cpg.step(dt)
            xs[k] = cpg.output()[0][0]
        return xs

    def exact_steps() -> np.ndarray:
        cpg = _exact_network(phase0)
        for _ in range(steps):
            cpg.step(dt)
        return cpg.phase

    def euler_run() -> np.ndarray:
        net = EulerGDCPG(N4, MU, A)
        net.phi = phase0.copy()
        xs = np.empty((steps, N4))
        for k in range(steps):
            xs[k] = net.step(dt, OMEGA, WALK.thigh, 0.0, theta)
        return xs

    def best(fn: Callable[[], np.ndarray]) -> float:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return min(times) * 1e3

    ref = _reference(phase0, dt * np.arange(1, steps + 1))
    return (best(exact_run), best(exact_steps), best(euler_run),
            float(np.abs(exact_run() - ref).max()), float(np.abs(euler_run() - ref).max()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="a few thousand ticks instead of 100k (a smoke test)")
    args = parser.parse_args(argv)
    ticks = 3000 if args.quick else 100_000
    repeats = 3 if args.quick else 20
    gc.collect()
    gc.freeze()
    gc.disable()
    print(f"gaitd controller benchmark: Python {platform.python_version()}, numpy "
          f"{np.__version__}, {platform.machine()}; shared, loaded machine: upper bounds")
    print(f"{'case':<44} {'ticks':>7} {'median µs':>10} {'p99 µs':>8}  target (median / p99)")
    cases = [
        ("quadruped walk, 8 driven joints, B=1", quadruped_layout(), "walk", 1, 0.004, 0.0),
        ("hexapod tripod, 18 joints, B=1", hexapod_layout(), "tripod", 1, 0.02, 0.0),
        ("hexapod wave, 18 joints, B=1", hexapod_layout(), "wave", 1, 0.02, 0.0),
        ("hexapod tripod, B=1, jittered dt (σ 20 µs)", hexapod_layout(), "tripod", 1, 0.02,
         20e-6),
        ("quadruped walk, B=30, per individual", quadruped_layout(), "walk", 30, 0.004, 0.0),
        ("hexapod tripod, B=30, per individual", hexapod_layout(), "tripod", 30, 0.02, 0.0),
    ]
    for name, layout, gait, batch, dt, jitter in cases:
        n = ticks if batch == 1 else max(1000, ticks // 10)
        per = _ticks(layout, gait, batch, n, dt=dt, jitter=jitter) / batch
        median, p99 = float(np.median(per)), float(np.percentile(per, 99))
        target = "≤ 20 / ≤ 50" if "hexapod" in name and batch == 1 else "-"
        ratio = f"  ({median / 20:.2f}× / {p99 / 50:.2f}×)" if target != "-" else ""
        print(f"{name:<44} {n:>7} {median:>10.1f} {p99:>8.1f}  {target}{ratio}")
    exact_ms, steps_ms, euler_ms, exact_err, euler_err = _network_costs(repeats)
    print(f"{'400 GD-CPG steps, exact (step only)':<44} {400:>7} "
          f"{steps_ms * 1e3 / 400:>10.1f} {'':>8}  total {steps_ms:.2f} ms "
          f"(≤ 2 ms: {steps_ms / 2:.2f}×; paper, MATLAB: ≈ 6 ms)")
    print(f"{'400 GD-CPG steps, exact (step + output)':<44} {400:>7} "
          f"{exact_ms * 1e3 / 400:>10.1f} {'':>8}  total {exact_ms:.2f} ms "
          f"(≤ 2 ms: {exact_ms / 2:.2f}×)")
    print(f"{'400 steps, explicit Euler baseline':<44} {400:>7} "
          f"{euler_ms * 1e3 / 400:>10.1f} {'':>8}  total {euler_ms:.2f} ms")
    print(f"cost per step, Euler / exact: {euler_ms / exact_ms:.2f}×;  max error against "
          f"the reference at dt = 50 ms: exact {exact_err:.1e}, Euler {euler_err:.1e} "
          f"(Euler / exact: {euler_err / max(exact_err, 1e-300):.1e}×)")
    gc.enable()
    gc.unfreeze()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
