"""Exact discretisation: the numpy matrix exponential and the critically damped closed form."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controllers import exact
from controllers.exact import Stepper, critically_damped, discretize, expm
from controllers.gaits import gaits_for
from controllers.layout import quadruped_layout
from controllers.locomotion import GaitCommand, Locomotion


@pytest.mark.parametrize("scale", [1e-3, 0.1, 1.0, 10.0, 60.0])
def test_expm_matches_scipy(scale: float) -> None:
    rng = np.random.default_rng(int(scale * 1000))
    a = rng.normal(size=(12, 12)) * scale / 4
    want = scipy.linalg.expm(a)
    assert np.abs(expm(a) - want).max() <= 1e-13 * max(1.0, np.abs(want).max())


def test_expm_of_a_jordan_block_is_closed_form() -> None:
    lam, t = -3.0, 0.7
    got = expm(np.array([[lam, 1.0], [0.0, lam]]) * t)
    want = np.exp(lam * t) * np.array([[1.0, t], [0.0, 1.0]])
    assert np.abs(got - want).max() < 1e-15


@pytest.mark.parametrize("bad", [np.zeros((2, 3)), np.array([[np.nan]]), np.zeros(3)])
def test_expm_rejects_bad_matrices(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="expm needs"):
        expm(bad)


@pytest.mark.parametrize("rate, dt", [(2.0, 0.05), (40.0, 0.01), (40.0, 0.2), (0.5, 3.0)])
def test_critically_damped_equals_the_matrix_exponential(rate: float, dt: float) -> None:
    m = expm(np.array([[0.0, 1.0], [-rate * rate / 4, -rate]]) * dt)
    assert np.abs(np.array(critically_damped(rate, dt)).reshape(2, 2) - m).max() < 1e-14


def test_discretize_with_input_matches_an_ode_solver() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 5)) - 2.0 * np.eye(5)
    b = rng.normal(size=(5, 2))
    z0, u, dt = rng.normal(size=5), rng.normal(size=2), 0.3
    e, f = discretize(a, b, dt)
    sol = solve_ivp(lambda _t, z: a @ z + b @ u, (0.0, dt), z0, method="DOP853",
                    rtol=1e-12, atol=1e-13)
    assert np.abs(e @ z0 + f @ u - sol.y[:, -1]).max() < 1e-10


def _system() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    a = rng.normal(size=(6, 6)) * 5.0 - 20.0 * np.eye(6)
    b = rng.normal(size=(6, 2)) * 10.0
    uz = np.concatenate([rng.normal(size=2), rng.normal(size=6)]).reshape(1, -1)
    return a, b, uz


@pytest.mark.parametrize("dt", [0.02, 0.0200037, 0.0199999999, 3e-6, 0.3])
def test_stepper_matches_the_exponential_for_any_dt(dt: float) -> None:
    a, b, uz = _system()
    out = np.empty((1, 12))
    Stepper(a, b).advance(uz, out, dt)
    e, f = discretize(a, b, dt)
    z = e @ uz[0, 2:] + f @ uz[0, :2]
    assert np.abs(out[0, :6] - z).max() < 1e-12
    assert np.abs(out[0, 6:] - (a @ z + b @ uz[0, :2])).max() < 1e-11


def test_stepper_result_does_not_depend_on_its_cache() -> None:
    a, b, uz = _system()
    warm, cold = Stepper(a, b), np.empty((1, 12))
    scratch = np.empty((1, 12))
    for dt in (0.0201, 0.02, 0.0199, 0.02002):
        warm.advance(uz, scratch, dt)
    warm.advance(uz, scratch, 0.0200037)
    Stepper(a, b).advance(uz, cold, 0.0200037)
    assert np.array_equal(scratch, cold)


def test_a_jittering_clock_reuses_its_propagators(monkeypatch: pytest.MonkeyPatch) -> None:
    """The loop hands the controller the real elapsed time, which jitters by hundreds of µs:
    a propagator (a matrix exponential, ~30× a cached step) must be computed once per grid
    point, not once per tick. Here the quadruped's GD-CPG network, 2000 ticks at 250 Hz
    (0.08 step units) ± 500 µs: it once computed one on almost every tick."""
    computed = []

    def counted(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        computed.append(dt)
        return discretize(a, b, dt)

    monkeypatch.setattr(exact, "discretize", counted)
    layout = quadruped_layout()
    loco = Locomotion(layout, gaits_for(layout), gait="walk")
    rng = np.random.default_rng(3)
    for jitter in rng.uniform(-5e-4, 5e-4, size=2000):
        loco.step(0.004 + jitter, GaitCommand("walk"), None)
    # 1 ms of jitter is 0.02 time units of 0.05 s: 15 grid points 1.4e-3 apart.
    assert 0 < len(computed) <= 20, len(computed)
