"""The quadruped walks in the twin as the paper's §5.4 walk does (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.paper import outcome_of, simulate, slope_device_x


@pytest.mark.slow
def test_the_rg_cpg_walk_makes_headway_and_stays_level() -> None:
    """Regression: the walk made 0.035 m/s rolling 0.43 rad peak to peak (issue 12). The
    paper's RG walk: 0.132 m/s, pitch −0.011…0.008, roll −0.027…0.028 rad."""
    run = simulate("quadruped", [("walk-rg", 12.0)])
    a = outcome_of(run, 0, 4.0)
    assert not a.fell
    assert a.speed > 0.06
    assert a.roll[1] - a.roll[0] < 2 * 0.055 and a.pitch[1] - a.pitch[0] < 2 * 0.019
    assert abs(run.y[0, -1]) < 0.2 * run.x[0, -1]
    assert np.isfinite(a.fitness)


@pytest.mark.slow
def test_the_rg_cpg_trot_crosses_the_slope_device_nose_up_then_nose_down() -> None:
    """Regression: with the walk's 0.02 m swing clearance the trot-slope stubbed its swing
    feet on the 11° ramp and took 29.8 s to cross (Table V's k_p, k_r, the trot's k_y); at
    H = 0.03 m (Eq. 10, docs/twin.md) it crosses in 16.9 s. Fig. 19: pitch < 0 going up,
    > 0 going down."""
    run = simulate("quadruped", [("trot-slope", 24.0)], terrain="slope")
    up_start, platform, _, down_end = slope_device_x()
    x, pitch = run.x[0], run.pitch[0]
    assert not run.fell[0]
    assert x.max() > down_end
    assert pitch[(x > up_start) & (x < platform)].mean() < 0.0
    assert pitch[(x > down_end - (platform - up_start)) & (x < down_end)].mean() > 0.0
