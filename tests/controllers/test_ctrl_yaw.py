"""Yaw feedback as a stride factor (controllers.feedback): the sign per side, the
wrap-around of the yaw error, the bound on the thigh, smoothness and replay."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.feedback import (
    MAX_STRIDE_CUT,
    MAX_STRIDE_STRETCH,
    STRIDE_RANGE,
    FeedbackGains,
    leg_signs,
    stride_factors,
)
from controllers.gaits import gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import Attitude, GaitCommand, Locomotion

FloatArray = npt.NDArray[np.float64]
LAYOUTS = {"hexapod": hexapod_layout(), "quadruped": quadruped_layout()}
GAIT = {"hexapod": "tripod", "quadruped": "trot"}
DT = {"hexapod": 0.02, "quadruped": 0.004}


def _thigh_signal(layout: RobotLayout, position: FloatArray) -> FloatArray:
    """Thigh angle per leg in signal space, (q − neutral)·direction [rad], (batch, n)."""
    idx = [layout.joint_names.index(f"{leg}_thigh") for leg in layout.leg_names]
    joints = [layout.joints[i] for i in idx]
    neutral = np.array([j.neutral for j in joints])
    direction = np.array([j.direction for j in joints])
    out: FloatArray = (position[:, idx] - neutral) * direction
    return out


def _thigh_scale(layout: RobotLayout) -> FloatArray:
    return np.array([layout.joints[layout.joint_names.index(f"{leg}_thigh")].scale
                     for leg in layout.leg_names])


def _walking(robot: str, ky: float, batch: int = 1) -> Locomotion:
    """Walking at full amplitude (1 s with a level, on-course attitude: the amplitude
    filter's rate is 40 /s), only k_y on."""
    layout = LAYOUTS[robot]
    loco = Locomotion(layout, gaits_for(layout), batch=batch,
                      gains=FeedbackGains(0.0, 0.0, ky), gait=GAIT[robot])
    for _ in range(round(1.0 / DT[robot])):
        loco.step(DT[robot], GaitCommand(GAIT[robot]), Attitude(0.0, 0.0, 0.0))
    return loco


@settings(max_examples=200, deadline=None)
@given(error=st.floats(-math.pi, math.pi), ky=st.floats(0.0, 100.0))
def test_the_side_to_turn_to_shortens_its_strides_the_other_stretches_once_it_has_stopped(
        error: float, ky: float) -> None:
    signs = leg_signs(hexapod_layout().legs)
    gains = FeedbackGains(0.0, 0.0, ky)
    s = stride_factors(np.array([error]), gains.yaw_weights(signs, 1))[0]
    left, right = signs[2] < 0, signs[2] > 0  # σ_y = −1 left, +1 right
    assert np.all(s >= -1.0) and np.all(s <= 1.2)
    inner = right if error > 0 else left  # yaw left of the heading: turn right
    cut = min(ky * abs(error), MAX_STRIDE_CUT)
    assert s[inner] == pytest.approx(1.0 - cut, abs=1e-12)
    stretch = MAX_STRIDE_STRETCH * min(max(ky * abs(error) - 1.0, 0.0), 1.0)
    assert s[~inner] == pytest.approx(1.0 + stretch, abs=1e-12)


@settings(max_examples=10, deadline=None)
@given(robot=st.sampled_from(sorted(LAYOUTS)),
       error=st.one_of(st.floats(-3.1, -0.05), st.floats(0.05, 3.1)),
       ky=st.floats(0.1, 10.0))
def test_a_yaw_error_scales_the_strides_of_one_side(robot: str, error: float,
                                                    ky: float) -> None:
    """Through the whole pipeline: row 1 turned by ``error`` from the heading, row 0 on
    course; row 1's thigh oscillation about its offset is row 0's times the stride
    factor — shortened on the side to turn to, stretched by at most a fifth on the
    other once the first has stopped."""
    layout = LAYOUTS[robot]
    loco = _walking(robot, ky, batch=2)
    rows = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, error]])
    dt, scale = DT[robot], _thigh_scale(layout)
    for _ in range(round(1.0 / dt)):  # the stride factors settle (rate a = 40 /s)
        out = loco.step(dt, GaitCommand(GAIT[robot]), rows)
    ratios = []
    for _ in range(round(0.5 / dt)):
        out = loco.step(dt, GaitCommand(GAIT[robot]), rows)
        swing = _thigh_signal(layout, out.position) - scale * loco.offset
        big = np.abs(swing[0]) > 0.2 * np.abs(swing[0]).max()
        ratios.append(np.where(big, swing[1] / np.where(big, swing[0], 1.0), np.nan))
    ratio = np.nanmedian(np.array(ratios), axis=0)
    side = np.array([1.0 if leg.side == "right" else -1.0 for leg in layout.legs])  # σ_y
    u = side * ky * error
    expected = 1.0 - np.clip(u, 0.0, MAX_STRIDE_CUT) + 0.2 * np.clip(-u - 1.0, 0.0, 1.0)
    assert ratio == pytest.approx(expected, abs=1e-6)


_STANDING = Locomotion(LAYOUTS["hexapod"], gaits_for(LAYOUTS["hexapod"]),
                       gains=FeedbackGains(0.0, 0.0, 1.0))  # the error is per step


@settings(max_examples=100, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), heading=st.floats(-math.pi, math.pi),
       turns=st.integers(-3, 3))
def test_the_yaw_error_wraps_the_short_way(yaw: float, heading: float, turns: int) -> None:
    """Whole turns of yaw or heading change nothing, and the side that shortens is the
    one of the short way round: |error| ≤ π."""
    def error(y: float, h: float) -> float:
        _STANDING.step(0.02, GaitCommand("tripod", heading=h), Attitude(0.0, 0.0, y))
        return float(_STANDING.yaw_error[0])

    base = error(yaw, heading)
    assert abs(base) <= math.pi
    assert math.cos(base) == pytest.approx(math.cos(yaw - heading), abs=1e-12)
    assert math.sin(base) == pytest.approx(math.sin(yaw - heading), abs=1e-12)
    assert error(yaw + 2.0 * math.pi * turns, heading) == pytest.approx(base, abs=1e-9) \
        or abs(base) > math.pi - 1e-9  # ±π are the same error
    assert error(yaw, heading - 2.0 * math.pi * turns) == pytest.approx(base, abs=1e-9) \
        or abs(base) > math.pi - 1e-9


def test_across_pi_the_robot_turns_the_short_way() -> None:
    """Yaw 3.1 rad against heading −3.1 rad is 0.08 rad to the right (not 6.2 to the
    left): the left legs shorten a little, the right ones not at all (a turn that small
    stops no side, so nothing stretches)."""
    loco = _walking("hexapod", 2.0)
    for _ in range(50):  # 1 s: the stride factors settle
        loco.step(0.02, GaitCommand("tripod", heading=-3.1), Attitude(0.0, 0.0, 3.1))
    left = np.array([leg.side == "left" for leg in LAYOUTS["hexapod"].legs])
    short = 6.2 - 2.0 * math.pi  # −0.083
    assert loco.yaw_error[0] == pytest.approx(short)
    assert loco.stride[0, left] == pytest.approx(1.0 + 2.0 * short)
    assert np.all(loco.stride[0, ~left] == 1.0)


angles = st.floats(-math.pi, math.pi)


@settings(max_examples=15, deadline=None)
@given(robot=st.sampled_from(sorted(LAYOUTS)), ky=st.floats(0.0, 100.0),
       script=st.lists(st.tuples(angles, angles, st.booleans(), st.integers(1, 20)),
                       min_size=1, max_size=8))
def test_no_heading_or_yaw_drives_a_thigh_beyond_the_gaits_own_excursion(
        robot: str, ky: float, script: list[tuple[float, float, bool, int]]) -> None:
    """Whatever the headings, yaw jumps and IMU gaps: every thigh stays within c ± 1.2·r
    of the gait (a fifth beyond what it does without feedback), and no joint target
    reaches a limit."""
    layout = LAYOUTS[robot]
    loco = _walking(robot, ky)
    lower, upper = layout.joint_array("lower"), layout.joint_array("upper")
    dt, scale = DT[robot], _thigh_scale(layout)
    for heading, yaw, imu, repeat in script:
        for _ in range(repeat):
            attitude = Attitude(0.0, 0.0, yaw) if imu else None
            out = loco.step(dt, GaitCommand(GAIT[robot], heading=heading), attitude)
            swing = _thigh_signal(layout, out.position) - scale * loco.offset
            assert np.all(np.abs(swing) <= 1.2 * scale * np.abs(loco.amplitude) + 1e-12)
            assert np.all(out.position > lower) and np.all(out.position < upper)
            assert np.all(loco.stride >= STRIDE_RANGE[0])
            assert np.all(loco.stride <= STRIDE_RANGE[1])


@pytest.mark.parametrize("robot", sorted(LAYOUTS))
def test_every_gaits_stretched_thigh_excursion_is_inside_the_joint_limits(robot: str) -> None:
    """The bound the yaw stride relies on, for every gait the robot can walk: the thigh's
    c ± 1.2·r (the largest stretch) stays clear of its joint limits."""
    layout = LAYOUTS[robot]
    assert STRIDE_RANGE == (-1.0, 1.2)
    for name, preset in gaits_for(layout).items():
        for leg in layout.leg_names:
            joint = layout.joints[layout.joint_names.index(f"{leg}_thigh")]
            reach = preset.offset + np.array([-1.2, 1.2]) * preset.thigh
            q = joint.neutral + joint.direction * joint.scale * reach
            assert joint.lower < q.min() and q.max() < joint.upper, (name, leg, q)


@pytest.mark.parametrize("robot", sorted(LAYOUTS))
def test_a_heading_step_moves_no_thigh_faster_than_its_actuator(robot: str) -> None:
    """The largest heading step (≈ π) with a high gain turns one side's strides from
    forward to backward, and an IMU lost mid-turn turns them back: both through the
    stride filter, never faster than the thigh's max_speed."""
    layout = LAYOUTS[robot]
    loco = _walking(robot, 50.0)
    dt = DT[robot]
    idx = [layout.joint_names.index(f"{leg}_thigh") for leg in layout.leg_names]
    limit = layout.joint_array("max_speed")[idx]
    last = loco.step(dt, GaitCommand(GAIT[robot]), Attitude(0.0, 0.0, 0.0)).position[0, idx]
    fastest, reversed_ = 0.0, False
    turn = GaitCommand(GAIT[robot], heading=math.pi - 0.01)
    for k in range(round(3.0 / dt)):
        attitude = Attitude(0.0, 0.0, 0.0) if k * dt < 1.5 else None  # IMU lost at 1.5 s
        q = loco.step(dt, turn, attitude).position[0, idx]
        speed = np.abs(q - last) / dt
        fastest = max(fastest, float((speed / limit).max()))
        reversed_ |= bool(loco.stride.min() < -0.99)
        last = q
    assert reversed_  # the step really asked for the largest change of stride
    assert np.allclose(loco.stride, 1.0, atol=1e-6)  # and the strides came back
    assert fastest < 1.0


def test_snapshot_and_restore_replay_a_turn_bit_exactly() -> None:
    layout = LAYOUTS["hexapod"]
    loco = _walking("hexapod", 5.0)
    turn = GaitCommand("tripod", heading=0.5)
    yaws = np.linspace(0.0, 0.4, 60)
    for yaw in yaws[:20]:
        loco.step(0.02, turn, Attitude(0.0, 0.0, float(yaw)))
    snap = loco.snapshot()
    original = [loco.step(0.02, turn, Attitude(0.0, 0.0, float(y))).position.copy()
                for y in yaws[20:]]
    fresh = Locomotion(layout, gaits_for(layout), gains=FeedbackGains(0.0, 0.0, 5.0))
    fresh.restore(snap)
    again = [fresh.step(0.02, turn, Attitude(0.0, 0.0, float(y))).position.copy()
             for y in yaws[20:]]
    assert all(np.array_equal(a, b) for a, b in zip(original, again, strict=True))
    assert loco.stride.min() < 0.9  # the snapshot was taken mid-turn
