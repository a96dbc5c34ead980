"""Stand-up ramps start where the joints are; the slope device has the paper's shape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_host.ramp import PoseRamp
from sim_stub.terrain import SlopeDevice, terrain_named


def test_ramp_starts_at_the_start_and_ends_at_the_goal_without_jumps() -> None:
    start, goal = np.array([0.3, -1.0]), np.array([1.2, -2.0])
    ramp = PoseRamp(start, goal, 2.0)
    poses = [ramp.step(0.01) for _ in range(200)]
    assert np.allclose(poses[0], start, atol=1e-4)
    assert np.allclose(poses[-1], goal) and ramp.done
    steps = np.abs(np.diff(np.array(poses), axis=0))
    # minimum jerk: the largest step is 15/8 of the average one
    assert steps.max() <= 1.9 * np.abs(goal - start).max() / 200


def test_ramp_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="positive"):
        PoseRamp(np.zeros(2), np.ones(2), 0.0)
    with pytest.raises(ValueError, match="shape"):
        PoseRamp(np.zeros(2), np.ones(3), 1.0)


def test_slope_device_matches_fig_17() -> None:
    slope = SlopeDevice()
    top = 0.7 * math.sin(math.radians(11))
    run = 0.7 * math.cos(math.radians(11))
    assert slope.height(slope.start - 0.1) == 0.0
    assert slope.height(slope.start + run / 2) == pytest.approx(top / 2)
    assert slope.height(slope.start + run + 0.25) == pytest.approx(top)
    assert slope.height(slope.start + 2 * run + 0.5 + 0.01) == 0.0
    assert terrain_named("flat").height(3.0) == 0.0
    with pytest.raises(ValueError, match="known: flat, slope"):
        terrain_named("moon")
