"""End to end: the service walks each simulated robot; the devices show what it commanded."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from simrun import SimRun, run_sim, shipped

from controllers.gaits import gaits_for
from firmware_host.app import layout_of
from firmware_host.service import walk_when_standing
from firmware_host.simulation import POWER_UP_FOLD

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

QUANTUM = math.radians(0.24)  # one LX-224HV position unit


def _mode_span(run: SimRun, mode: str) -> tuple[float, float]:
    starts = [t for t, m in run.modes if m == mode]
    assert starts, f"never entered {mode}: {run.modes}"
    later = [t for t, m in run.modes if t > starts[0] and m != mode]
    return starts[0], (later[0] if later else run.times[-1])


def _thigh_signals(run: SimRun, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
    d = run.description
    keep = (run.times >= t0) & (run.times <= t1)
    cols, names = [], []
    for leg in d.legs:
        ((i, j),) = [
            (i, j) for i, j in enumerate(d.joints) if j.leg == leg.name and j.role == "thigh"
        ]
        cols.append((run.joints[keep, i] - j.neutral) * j.direction)
        names.append(leg.name)
    return run.times[keep], np.array(cols), names


def _measured_lags(times: np.ndarray, signals: np.ndarray, omega: float) -> np.ndarray:
    """Lag of each leg behind the first, from the fundamental at ``omega`` [rad/s]."""
    z = (signals - signals.mean(axis=1, keepdims=True)) @ np.exp(-1j * omega * times)
    return np.mod(-np.angle(z / z[0]), 2 * math.pi)


CASES = [("hexapod", "tripod"), ("hexapod", "wave"), ("quadruped", "walk"), ("quadruped", "trot")]


@functools.cache
def _walk(robot: str, gait: str | None = None) -> SimRun:
    """One run per robot and gait (``None``: the robot's default) for the tests that read
    it: power-up, stand-up, a walk long enough to settle and measure, walk-down. It runs in
    the first test that asks, so that test's leak check covers the simulator."""
    description = shipped(robot)
    if gait is None:
        return _walk(robot, description.default_gait)
    return run_sim(description, duration=7.5, script=walk_when_standing(gait))


@pytest.mark.parametrize(("robot", "gait"), CASES)
def test_commanded_gait_arrives_at_the_devices(robot: str, gait: str) -> None:
    run = _walk(robot, gait)
    description = run.description
    assert run.summary.faults == [] and run.summary.final_mode == "unloaded"
    walk_start, walk_end = _mode_span(run, "walk")
    # Let the gait change settle (the paper: ≈ 2 s), then measure the phase relations.
    times, signals, legs = _thigh_signals(run, walk_start + 3.0, walk_end)
    assert times[-1] - times[0] > 3.0
    preset = gaits_for(layout_of(description))[gait]
    expected = np.mod([preset.lag(leg) - preset.lag(legs[0]) for leg in legs], 2 * math.pi)
    measured = _measured_lags(times, signals, preset.omega_per_second)
    error = np.angle(np.exp(1j * (measured - expected)))
    assert np.all(np.abs(error) < 0.35), dict(zip(legs, np.round(measured, 2), strict=False))
    assert np.ptp(signals, axis=1).min() > 0.1 * preset.thigh * 2 * min(
        j.scale for j in description.joints if j.role == "thigh"
    )


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_limits_hold_and_standup_starts_where_the_joints_are(robot: str) -> None:
    run = _walk(robot)
    description = run.description
    lower = np.array([j.lower for j in description.joints])
    upper = np.array([j.upper for j in description.joints])
    assert np.all(run.joints >= lower - QUANTUM) and np.all(run.joints <= upper + QUANTUM)
    neutral = np.array([j.neutral for j in description.joints])
    power_up = neutral + POWER_UP_FOLD * (lower - neutral)
    assert np.allclose(run.joints[0], power_up, atol=0.02), "the sim did not start folded"
    standup_start, standup_end = _mode_span(run, "standup")
    during = (run.times >= standup_start) & (run.times <= standup_end)
    first = run.joints[during][0]
    assert np.allclose(first, power_up, atol=0.05), "stand-up jumped instead of ramping"
    speed = np.array([j.max_speed for j in description.joints])
    steps = np.abs(np.diff(run.joints[during], axis=0))
    dts = np.diff(run.times[during])[:, None]
    assert np.all(steps <= speed * dts * 1.5 + 2 * QUANTUM)
    # after the ramp the joints reached the stand pose
    stand_start, _ = _mode_span(run, "stand")
    at_stand = run.joints[np.searchsorted(run.times, stand_start) - 1]
    assert np.allclose(at_stand, neutral, atol=0.05)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_walk_down_ends_unloaded(robot: str) -> None:
    run = _walk(robot)
    order = [m for _, m in run.modes]
    assert order[:4] == ["init", "standup", "stand", "walk"]
    assert order[4:] == ["stopping", "stand", "rest"]
    assert run.summary.final_mode == "unloaded"
    assert all(run.limp_at_end)
