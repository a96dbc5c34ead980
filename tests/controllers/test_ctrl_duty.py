"""BI-GD-CPG duty warp (Eq. 4): the warp itself and the duty factor measured on the robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctrl_helpers import period_of, run

from controllers.duty import DutyWarp, bi_gd_cpg
from controllers.gaits import HEXAPOD_GAITS, QUADRUPED_GAITS, gaits_for
from controllers.layout import hexapod_layout, quadruped_layout
from controllers.locomotion import GaitCommand

PHI = np.linspace(-20.0, 20.0, 4001).reshape(1, -1)


def test_table_xi_frequencies_give_the_papers_duty_factors() -> None:
    omega, beta = bi_gd_cpg(math.pi / 10, math.pi / 20)  # tetrapod, per step
    assert beta == pytest.approx(2 / 3) and 2 * math.pi / omega == pytest.approx(30.0)
    omega, beta = bi_gd_cpg(math.pi / 10, math.pi / 50)  # wave
    assert beta == pytest.approx(5 / 6) and 2 * math.pi / omega == pytest.approx(60.0)
    with pytest.raises(ValueError, match="must be > 0"):
        bi_gd_cpg(0.0, 1.0)


def test_half_duty_is_the_identity() -> None:
    rate = np.ones_like(PHI)
    w, w_rate = DutyWarp()(PHI, rate, 0.5, 0.0)
    assert w is PHI and w_rate is rate


@pytest.mark.parametrize("beta", [0.2, 0.5 + 1e-9, 2 / 3, 5 / 6])
def test_warp_is_continuous_monotonic_and_fixes_touchdown_and_liftoff(beta: float) -> None:
    warp = DutyWarp()
    w, _ = warp(PHI, np.ones_like(PHI), beta, 0.0)
    unwrapped = np.unwrap(w[0])
    assert np.all(np.diff(unwrapped) > 0.0)
    assert np.abs(np.diff(np.sin(w[0]))).max() < 0.05  # no jump in the output
    touchdown, _ = warp(np.array([[-math.pi / 2]]), np.ones((1, 1)), beta, 0.0)
    liftoff, _ = warp(np.array([[-math.pi / 2 + 2 * math.pi * beta]]), np.ones((1, 1)), beta,
                      0.0)
    assert touchdown[0, 0] == pytest.approx(-math.pi / 2)
    assert liftoff[0, 0] == pytest.approx(math.pi / 2)
    # Fraction of the cycle spent in support (rising half, cos w > 0) is β.
    cycle = np.linspace(0.0, 2 * math.pi, 100_000, endpoint=False).reshape(1, -1)
    cw, _ = warp(cycle, np.ones_like(cycle), beta, 0.0)
    assert (np.cos(cw) > 0.0).mean() == pytest.approx(beta, abs=1e-4)


@pytest.mark.parametrize("beta", [0.3, 2 / 3, 5 / 6])
def test_warp_rate_includes_both_phase_and_duty_motion(beta: float) -> None:
    warp, h = DutyWarp(), 1e-6
    phi = PHI[:, ::7]
    _, rate = warp(phi, np.full_like(phi, 2.0), beta, 0.7)
    plus, _ = warp(phi + 2.0 * h, phi, beta + 0.7 * h, 0.0)
    minus, _ = warp(phi - 2.0 * h, phi, beta - 0.7 * h, 0.0)
    psi = np.mod(phi + math.pi / 2, 2 * math.pi)  # away from the two breaks of w
    far = (np.abs(psi - 2 * math.pi * beta) > 1e-3) & (np.minimum(psi, 2 * math.pi - psi) > 1e-3)
    numeric = (plus - minus) / (2 * h)
    assert np.abs((numeric - rate)[far]).max() < 1e-5


DUTIES = [(QUADRUPED_GAITS, g, 0.5) for g in ("walk", "trot", "gallop")] + [
    (HEXAPOD_GAITS, "tripod", 0.5), (HEXAPOD_GAITS, "tetrapod", 2 / 3),
    (HEXAPOD_GAITS, "wave", 5 / 6)]


@pytest.mark.parametrize("family, gait, duty", DUTIES, ids=[d[1] for d in DUTIES])
def test_measured_duty_factor_of_every_gait(family: dict[str, object], gait: str,
                                            duty: float) -> None:
    layout = quadruped_layout() if family is QUADRUPED_GAITS else hexapod_layout()
    period = period_of(gaits_for(layout)[gait])
    dt = 0.002
    result = run(layout, [(3.0 + 2 * period, GaitCommand(gait))], dt)
    _, rate = result.signal("thigh")
    last = rate[-round(2 * period / dt):]
    measured = (last > 0.0).mean(axis=0)  # support: the thigh signal rises (§3.3)
    assert np.abs(measured - duty).max() <= 0.01 * duty
