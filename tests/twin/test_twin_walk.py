"""The quadruped walks in the twin as the paper's §5.4 walk does (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.paper import outcome_of, simulate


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
