"""Vestibular feedback (Eq. 11–13): signs by leg position, knee counter-rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.feedback import Attitude, FeedbackGains, leg_signs
from controllers.gaits import QUADRUPED_GAITS, gaits_for
from controllers.layout import hexapod_layout, quadruped_layout
from controllers.locomotion import GaitCommand, Locomotion

QUAD = quadruped_layout()
STAND = GaitCommand("walk", walking=False)


def _standing_delta(attitude: Attitude, heading: float = 0.0) -> dict[str, float]:
    """Joint change from the stand pose caused by ``attitude`` alone (robot stopped)."""
    loco = Locomotion(QUAD, gaits_for(QUAD), gait="walk")
    out = loco.step(0.01, GaitCommand("walk", heading=heading, walking=False), attitude)
    delta = out.position[0] - loco.stand_pose()
    return dict(zip(QUAD.joint_names, delta.tolist(), strict=True))


def test_signs_follow_leg_position() -> None:
    signs = leg_signs(hexapod_layout().legs)  # FL, ML, RL, FR, MR, RR
    assert signs[0].tolist() == [-1, 0, 1, -1, 0, 1]  # σ_p: front −1, rear +1, middle 0
    assert signs[1].tolist() == [1, 1, 1, -1, -1, -1]  # σ_r: left +1, right −1
    assert signs[2].tolist() == [-1, -1, -1, 1, 1, 1]  # σ_y: left −1, right +1


def test_upslope_flexes_the_front_legs_and_extends_the_rear() -> None:
    kp = QUADRUPED_GAITS["walk"].gains.kp
    delta = _standing_delta(Attitude(roll=0.0, pitch=-0.1, yaw=0.0))  # nose up (§5.3)
    for leg in ("FL", "FR"):
        assert delta[f"{leg}_thigh"] == pytest.approx(kp * 0.1)  # thigh angle increases
    for leg in ("RL", "RR"):
        assert delta[f"{leg}_thigh"] == pytest.approx(-kp * 0.1)
    for leg in ("FL", "FR", "RL", "RR"):
        # Eq. 13: the knee turns back by what the thigh turned; the hip does not move.
        assert delta[f"{leg}_knee"] == pytest.approx(-delta[f"{leg}_thigh"])
        assert delta[f"{leg}_hip"] == 0.0


def test_downslope_is_the_mirror_image() -> None:
    up = _standing_delta(Attitude(0.0, -0.1, 0.0))
    down = _standing_delta(Attitude(0.0, 0.1, 0.0))
    assert all(down[k] == pytest.approx(-v) for k, v in up.items())


def test_roll_lowers_the_high_side() -> None:
    kr = QUADRUPED_GAITS["walk"].gains.kr
    delta = _standing_delta(Attitude(roll=0.2, pitch=0.0, yaw=0.0))  # right side down
    assert delta["FL_thigh"] == pytest.approx(kr * 0.2)
    assert delta["FR_thigh"] == pytest.approx(-kr * 0.2)


def test_yaw_adds_no_offset_to_a_standing_robot() -> None:
    """Yaw acts on the stride (test_ctrl_yaw.py); standing, there is no stride to scale."""
    drifted_left = _standing_delta(Attitude(0.0, 0.0, 0.3), heading=0.0)
    assert all(v == 0.0 for v in drifted_left.values())


def test_no_attitude_means_no_feedback() -> None:
    loco = Locomotion(QUAD, gaits_for(QUAD), gait="walk")
    loco.step(0.01, STAND, Attitude(0.1, 0.2, 0.3))
    out = loco.step(0.01, STAND, None)
    assert np.array_equal(out.position[0], loco.stand_pose())
    assert np.all(loco.feed == 0.0)


def test_a_population_of_gains_runs_in_one_step() -> None:
    kp = np.array([0.0, 0.5, 1.0])
    gains = FeedbackGains(kp=kp, kr=np.zeros(3), ky=np.zeros(3))
    loco = Locomotion(QUAD, gaits_for(QUAD), batch=3, gains=gains, gait="walk")
    loco.step(0.01, STAND, Attitude(0.0, -0.2, 0.0))
    fl = QUAD.leg_index("FL")
    assert loco.feed[:, fl] == pytest.approx(kp * 0.2)


@pytest.mark.parametrize("kwargs", [{"roll": math.nan}, {"pitch": math.inf}, {"yaw": "0"}])
def test_bad_attitude_is_refused(kwargs: dict[str, object]) -> None:
    values: dict[str, object] = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0} | kwargs
    with pytest.raises(ValueError, match=r"Attitude: \w+ must be a finite number"):
        Attitude(**values)  # type: ignore[arg-type]


def test_bad_gains_are_refused() -> None:
    with pytest.raises(ValueError, match="FeedbackGains: kp"):
        FeedbackGains(math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="FeedbackGains: kr has shape"):
        Locomotion(QUAD, gaits_for(QUAD), batch=3, gains=FeedbackGains(0.1, np.ones(2), 0.0))


@pytest.mark.parametrize("per_row_gains", [False, True])
def test_each_row_can_have_its_own_attitude(per_row_gains: bool) -> None:
    kp = QUADRUPED_GAITS["walk"].gains.kp
    gains = FeedbackGains(np.full(3, kp), np.zeros(3), np.zeros(3)) if per_row_gains else None
    loco = Locomotion(QUAD, gaits_for(QUAD), batch=3, gains=gains, gait="walk")
    rows = np.array([[0.0, -0.1, 0.0], [0.0, 0.0, 0.0], [0.0, 0.2, 0.0]])  # roll, pitch, yaw
    out = loco.step(0.01, STAND, rows)
    fl, thigh = QUAD.leg_index("FL"), QUAD.joint_names.index("FL_thigh")
    assert loco.feed[:, fl] == pytest.approx(-kp * rows[:, 1])  # front: σ_p = −1
    assert out.position[:, thigh] - 1.2 == pytest.approx(-kp * rows[:, 1])


@pytest.mark.parametrize("bad", [np.zeros((2, 3)), np.array([[0.0, np.nan, 0.0]] * 3), "up"])
def test_bad_attitude_rows_are_refused_and_change_nothing(bad: object) -> None:
    loco, twin = (Locomotion(QUAD, gaits_for(QUAD), batch=3, gait="walk") for _ in range(2))
    with pytest.raises(ValueError, match=r"attitude must be an Attitude or a finite \(3, 3\)"):
        loco.step(0.01, GaitCommand("walk"), bad)  # type: ignore[arg-type]
    a, b = loco.step(0.01, GaitCommand("walk"), None), twin.step(0.01, GaitCommand("walk"), None)
    assert np.array_equal(a.position, b.position)
