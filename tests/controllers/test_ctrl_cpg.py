"""GD-CPG network (Eq. 1–3): exact stepping, convergence to every preset, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.cpg import GDCPG
from controllers.gaits import HEXAPOD_GAITS, QUADRUPED_GAITS, GaitPreset

N = 6
MU = np.array([4.0, 7.0, 10.0, 13.0, 6.0, 9.0])  # non-uniform, 1/s
A = np.array([40.0, 30.0, 48.0, 40.0, 20.0, 35.0])  # 1/s
P = 10.0  # pattern filter rate, 1/s
LAGS0 = np.array([0.0, math.pi, 0.0, math.pi, 0.0, math.pi])
LAGS1 = np.array([0.0, 2.4, 0.9, 3.6, -0.5, 2.2])  # each within 1 rad of LAGS0


def _network(batch: int = 1) -> GDCPG:
    """Tripod-like start, then new targets: every filter is in its transient."""
    cpg = GDCPG(N, MU, A, batch, pattern_rate=P)
    cpg.set_targets(2.0 * math.pi, 1.0, 0.2, LAGS0, 0.5)
    rng = np.random.default_rng(7)
    cpg.reset(phase=-LAGS0 + rng.uniform(-0.3, 0.3, N), amplitude=0.3, offset=-0.1)
    cpg.set_targets(3.0, 2.5, 0.5, LAGS1, 2.0 / 3.0)
    return cpg


def _rhs(state: np.ndarray, omega: float, R: float, C: float, theta: np.ndarray) -> np.ndarray:
    """Eq. 1–3 with μ on the Θ̃ term and the pattern filter, written out term by term."""
    n = N
    phi, om, omd, r, rd, c, cd = (state[i * n:(i + 1) * n] for i in range(7))
    th, thd = state[7 * n: 8 * n - 1], state[8 * n - 1:]
    dphi = np.empty(n)
    for i in range(n):
        coupling = 0.0
        if i > 0:
            coupling += phi[i - 1] - phi[i] - th[i - 1]
        if i < n - 1:
            coupling += phi[i + 1] - phi[i] + th[i]
        dphi[i] = om[i] + MU[i] * coupling
    return np.concatenate([
        dphi,
        omd, P * (P / 4 * (omega - om) - omd),
        rd, A * (A / 4 * (R - r) - rd),
        cd, A * (A / 4 * (C - c) - cd),
        thd, P * (P / 4 * (theta - th) - thd),
    ])


def _observed(cpg: GDCPG) -> np.ndarray:
    return np.concatenate([cpg.phase[0], cpg.amplitude[0], cpg.amplitude_rates[0, 0],
                           cpg.offset[0], cpg.offset_rate[0], cpg.pattern[0],
                           cpg.phase_rate[0]])


def _reference(t_end: float) -> np.ndarray:
    """Solve the ODE from the state :func:`_network` starts in, return the observables."""
    cpg = _network()
    theta0 = np.diff(LAGS0)
    assert np.allclose(cpg.pattern[0], theta0)  # the reset kept the pattern as given
    z0 = np.concatenate([cpg.phase[0], np.full(N, 2.0 * math.pi), np.zeros(N),
                         np.full(N, 0.3), np.zeros(N), np.full(N, -0.1), np.zeros(N),
                         theta0, np.zeros(N - 1)])
    args = (3.0, 2.5, 0.5, np.diff(LAGS1))
    sol = solve_ivp(lambda _t, z: _rhs(z, *args), (0.0, t_end), z0, method="DOP853",
                    rtol=1e-11, atol=1e-12)
    z = sol.y[:, -1]
    n = N
    return np.concatenate([z[:n], z[3 * n:4 * n], z[4 * n:5 * n], z[5 * n:6 * n],
                           z[6 * n:7 * n], z[7 * n:8 * n - 1], _rhs(z, *args)[:n]])


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.05, 0.2])
def test_one_step_agrees_with_solve_ivp(dt: float) -> None:
    cpg = _network()
    cpg.step(dt)
    assert np.abs(_observed(cpg) - _reference(dt)).max() < 1e-9


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.05, 0.2])
def test_many_steps_agree_with_solve_ivp(dt: float) -> None:
    cpg = _network()
    for _ in range(round(1.0 / dt)):
        cpg.step(dt)
    assert np.abs(_observed(cpg) - _reference(1.0)).max() < 1e-9


@pytest.mark.parametrize("dt", [0.0100037, 0.0199962, 0.00400001])
def test_jittered_tick_lengths_are_exact_too(dt: float) -> None:
    cpg = _network()
    cpg.step(dt)
    assert np.abs(_observed(cpg) - _reference(dt)).max() < 1e-9


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.05])
def test_ten_steps_equal_one_step_of_ten_times_dt(dt: float) -> None:
    many, one = _network(), _network()
    for _ in range(10):
        many.step(dt)
    one.step(10 * dt)
    assert np.abs(_observed(many) - _observed(one)).max() < 1e-12
    assert abs(many.duty - one.duty) < 1e-12


def test_duty_follows_the_critically_damped_filter() -> None:
    cpg = _network()
    cpg.step(0.13)
    k, t = P / 2, 0.13
    want = 2 / 3 + math.exp(-k * t) * (0.5 - 2 / 3) * (1 + k * t)
    assert abs(cpg.duty - want) < 1e-14
    for _ in range(200):
        cpg.step(0.05)
    assert cpg.duty == 2 / 3 and cpg.duty_rate == 0.0  # settled exactly


def test_output_derivative_is_the_time_derivative_of_the_output() -> None:
    cpg = _network()
    cpg.step(0.17)
    h = 1e-5
    x0, rate = cpg.output()
    cpg.step(h)
    x1, _ = cpg.output()
    cpg.step(h)
    x2, _ = cpg.output()
    numeric = (-3 * x0 + 4 * x1 - x2) / (2 * h)
    assert np.abs(numeric - rate).max() < 1e-5 * max(1.0, np.abs(rate).max())


def test_batch_rows_are_independent_networks() -> None:
    batch = GDCPG(N, MU, A, 3, pattern_rate=P)
    omegas, amps = np.array([[1.0], [2.0], [3.0]]), np.array([[0.5], [1.0], [2.0]])
    batch.set_targets(omegas, amps, 0.0, LAGS0)
    batch.reset(np.zeros(N))
    singles = []
    for row in range(3):
        one = GDCPG(N, MU, A, 1, pattern_rate=P)
        one.set_targets(omegas[row, 0], amps[row, 0], 0.0, LAGS0)
        one.reset(np.zeros(N))
        singles.append(one)
    for _ in range(50):
        batch.step(0.02)
        for one in singles:
            one.step(0.02)
    for row, one in enumerate(singles):  # equal up to BLAS summation order
        assert np.abs(batch.phase[row] - one.phase[0]).max() < 1e-12
        assert np.abs(batch.amplitude[row] - one.amplitude[0]).max() < 1e-12


def test_phases_are_wrapped_by_a_common_multiple_of_two_pi() -> None:
    cpg = GDCPG(N, MU, A, pattern_rate=P)
    cpg.set_targets(2.0, 1.0, 0.0, LAGS1)
    cpg.reset(-LAGS1 + 2 * math.pi * 1024)
    before = cpg.phase[0] - cpg.phase[0, 0]
    cpg.step(0.01)
    assert abs(cpg.phase[0, 0]) < 2 * math.pi
    assert np.abs((cpg.phase[0] - cpg.phase[0, 0]) - before).max() < 1e-9


def _converged(preset: GaitPreset, mu: np.ndarray, seed: int) -> tuple[GDCPG, float]:
    legs = preset.legs
    n = len(legs)
    lags = np.array([preset.lag(leg) for leg in legs])
    cpg = GDCPG(n, mu, preset.a / preset.step_length, 1,
                pattern_rate=preset.pattern_rate / preset.step_length)
    cpg.set_targets(preset.omega_per_second, preset.thigh, preset.offset, lags, preset.duty)
    cpg.reset(np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n))
    peak = 0.0
    for _ in range(400):
        cpg.step(0.025)
        peak = max(peak, float(cpg.amplitude.max()))
    return cpg, peak


ALL_SIX = [QUADRUPED_GAITS[g] for g in ("walk", "trot", "gallop")] + [
    HEXAPOD_GAITS[g] for g in ("tripod", "tetrapod", "wave")]


@pytest.mark.parametrize("preset", ALL_SIX, ids=lambda p: p.name)
@pytest.mark.parametrize("uniform", [True, False], ids=["uniform-mu", "nonuniform-mu"])
def test_phase_differences_converge_to_the_preset(preset: GaitPreset, uniform: bool) -> None:
    n = len(preset.legs)
    base = preset.mu / preset.step_length
    mu = np.full(n, base) if uniform else base * np.linspace(0.4, 1.6, n)
    for seed in range(3):
        cpg, peak = _converged(preset, mu, seed)
        lags = np.array([preset.lag(leg) for leg in preset.legs])
        measured = cpg.phase[0, 0] - cpg.phase[0]  # lag of each leg behind the first
        error = np.angle(np.exp(1j * (measured - (lags - lags[0]))))
        assert np.abs(error).max() < 1e-6
        assert np.abs(cpg.amplitude - preset.thigh).max() < 1e-9
        assert peak <= preset.thigh * (1 + 1e-12)  # no overshoot


def test_amplitude_rises_monotonically_to_R() -> None:
    cpg = GDCPG(4, 5.0, 40.0)
    cpg.set_targets(3.0, 2.0, 0.0, np.zeros(4))
    cpg.reset(np.zeros(4))
    last = 0.0
    for _ in range(300):
        cpg.step(0.005)
        now = float(cpg.amplitude[0, 0])
        assert last <= now <= 2.0
        last = now


@pytest.mark.parametrize("kwargs, match", [
    ({"omega": math.nan}, "omega must be finite"),
    ({"R": -1.0}, "R .* ≥ 0"),
    ({"R": np.ones(5)}, "R must broadcast"),
    ({"C": math.inf}, "C must be finite"),
    ({"offsets": np.ones(3)}, "offsets must broadcast"),
    ({"duty": 1.0}, "duty must be"),
    ({"duty": math.nan}, "duty must be"),
])
def test_bad_targets_are_refused_and_change_nothing(kwargs: dict[str, object], match: str) -> None:
    cpg = _network()
    before = cpg.snapshot()
    args: dict[str, object] = {"omega": 1.0, "R": 1.0, "C": 0.0, "offsets": LAGS0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        cpg.set_targets(**args)  # type: ignore[arg-type]
    after = cpg.snapshot()
    assert np.array_equal(before.inputs, after.inputs) and before.beta == after.beta
    assert np.array_equal(before.state, after.state)


@pytest.mark.parametrize("dt", [math.nan, math.inf, -0.01, "0.01"])
def test_bad_dt_is_refused_and_changes_nothing(dt: object) -> None:
    cpg = _network()
    before = cpg.snapshot()
    with pytest.raises(ValueError, match="dt must be"):
        cpg.step(dt)  # type: ignore[arg-type]
    assert np.array_equal(before.state, cpg.snapshot().state)


@pytest.mark.parametrize("args, match", [
    ((1, 1.0, 1.0), "n must be"),
    ((4, 0.0, 1.0), "mu must be"),
    ((4, np.ones(3), 1.0), "mu must be a scalar or have shape"),
    ((4, 1.0, -2.0), "a must be"),
    ((4, 1.0, 1.0, 0), "batch must be"),
])
def test_bad_construction_is_refused(args: tuple[object, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GDCPG(*args)  # type: ignore[arg-type]


def test_snapshot_restore_continues_bit_exactly() -> None:
    a, b = _network(), GDCPG(N, 1.0, 1.0)
    for _ in range(7):
        a.step(0.0133)
    b.restore(a.snapshot())
    for dt in (0.01, 0.0100071, 0.2, 0.003):
        a.step(dt)
        b.step(dt)
        assert np.array_equal(_observed(a), _observed(b)) and a.duty == b.duty


def test_restore_refuses_a_snapshot_of_another_shape() -> None:
    with pytest.raises(ValueError, match="does not fit"):
        GDCPG(4, 1.0, 1.0).restore(_network().snapshot())


def test_state_views_are_read_only() -> None:
    cpg = _network()
    with pytest.raises(ValueError, match="read-only"):
        cpg.phase[0, 0] = 1.0
