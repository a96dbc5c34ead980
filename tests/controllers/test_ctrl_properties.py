"""Property tests: whatever valid parameters and command sequences, outputs stay finite and
joint targets stay inside their limits (docs/design.md §9)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.cpg import GDCPG
from controllers.gaits import gaits_for
from controllers.layout import hexapod_layout, quadruped_layout
from controllers.locomotion import (
    MAX_AMPLITUDE_SCALE,
    MAX_SPEED_SCALE,
    Attitude,
    GaitCommand,
    Locomotion,
)

LAYOUTS = {"hexapod": hexapod_layout(), "quadruped": quadruped_layout()}
angle = st.floats(-math.pi, math.pi)
attitudes = st.one_of(st.none(), st.builds(Attitude, angle, angle, angle))


def commands(gaits: list[str]) -> st.SearchStrategy[GaitCommand]:
    return st.builds(
        GaitCommand,
        gait=st.sampled_from(gaits),
        speed=st.floats(1e-3, MAX_SPEED_SCALE),
        amplitude=st.floats(0.0, MAX_AMPLITUDE_SCALE),
        heading=st.floats(-10.0, 10.0),
        walking=st.booleans(),
    )


@st.composite
def scripts(draw: st.DrawFn) -> tuple[str, list[tuple[float, GaitCommand, Attitude | None, int]]]:
    robot = draw(st.sampled_from(sorted(LAYOUTS)))
    gaits = sorted(gaits_for(LAYOUTS[robot]))
    steps = draw(st.lists(
        st.tuples(st.floats(0.0, 0.3), commands(gaits), attitudes, st.integers(1, 40)),
        min_size=1, max_size=6))
    return robot, steps


@settings(max_examples=40, deadline=None)
@given(scripts(), st.booleans())
def test_targets_stay_finite_and_inside_limits(script: tuple[str, list[tuple[
        float, GaitCommand, Attitude | None, int]]], with_gains: bool) -> None:
    robot, steps = script
    layout = LAYOUTS[robot]
    lower, upper = layout.joint_array("lower"), layout.joint_array("upper")
    loco = Locomotion(layout, gaits_for(layout), batch=2)
    for dt, command, attitude, repeat in steps:
        for _ in range(repeat):
            out = loco.step(dt, command, attitude)
            assert np.all(np.isfinite(out.position)) and np.all(np.isfinite(out.velocity))
            assert np.all(out.position >= lower) and np.all(out.position <= upper)
    assert np.all(np.isfinite(loco.phase)) and np.all(np.isfinite(loco.feed))


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 8),
    mu=st.floats(0.01, 50.0),
    a=st.floats(0.01, 100.0),
    omega=st.floats(-20.0, 20.0),
    amplitude=st.floats(0.0, 10.0),
    duty=st.floats(0.05, 0.95),
    seed=st.integers(0, 2**16),
    dts=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20),
)
def test_network_outputs_stay_finite(*, n: int, mu: float, a: float, omega: float,
                                     amplitude: float, duty: float, seed: int,
                                     dts: list[float]) -> None:
    rng = np.random.default_rng(seed)
    cpg = GDCPG(n, mu * rng.uniform(0.5, 1.5, n), a)
    cpg.set_targets(omega, amplitude, rng.uniform(-1, 1), rng.uniform(0, 2 * math.pi, n), duty)
    cpg.reset(rng.uniform(0, 2 * math.pi, n))
    for dt in dts:
        cpg.step(dt)
        x, rate = cpg.output()
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(rate))
        assert np.all(np.abs(x) <= amplitude + 1.0 + 1e-9)  # |c| ≤ 1 with no overshoot
