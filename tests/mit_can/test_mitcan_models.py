"""Motor-model table and joint descriptions: every bad field is refused by name."""

from __future__ import annotations

import math

import pytest

from drivers.mit_can.models import MODELS, MotorJoint, MotorLimits, limits_for


def test_the_table_has_the_issue_models() -> None:
    assert set(MODELS) == {"AK80-6", "AK80-9", "AK10-9", "AK70-10", "Mini Cheetah", "Table-VIII"}
    assert limits_for("AK10-9").t_max == 65.0
    assert all(m.kp_max == 500 and m.kd_max == 5 and m.p_max == 12.5
               for name, m in MODELS.items() if name != "Table-VIII")
    paper = limits_for("Table-VIII")  # the paper's 210 N·m joint (Table VIII)
    assert (paper.t_max, paper.kp_max, paper.kd_max) == (210.0, 5000.0, 100.0)


def test_unknown_model_lists_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown motor model 'AK99'.*AK10-9, AK70-10"):
        limits_for("AK99")
    with pytest.raises(ValueError, match="unknown motor model"):
        MotorJoint(1, "knee", -1, 1, kp=1, kd=0.1, model="AK99")


def test_limits_override_the_model() -> None:
    mine = MotorLimits(p_max=95.5, v_max=45, t_max=18)
    joint = MotorJoint(1, "hip", -50, 50, kp=1, kd=0.1, limits=mine)
    assert joint.motor_limits is mine


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"can_id": 0}, "can_id must be 1–127"),
        ({"can_id": 128}, "can_id must be 1–127"),
        ({"sign": 0}, "sign must be"),
        ({"reply_length": 7}, "reply_length must be 6 or 8"),
        ({"lower": 1.0, "upper": 1.0}, "must be below upper"),
        ({"upper": math.nan}, "must be finite"),
        ({"kp": -1.0}, "kp -1.0 outside"),
        ({"kp": 501.0}, "kp 501.0 outside"),
        ({"kd": 6.0}, "kd 6.0 outside"),
        ({"upper": 13.0}, "outside the motor's ±12.5 rad"),
        ({"zero_offset": -12.0}, "outside the motor's ±12.5 rad"),
    ],
)
def test_bad_joint_fields_are_refused_by_name(kwargs: dict[str, float], message: str) -> None:
    fields: dict = {
        "can_id": 2,
        "name": "thigh",
        "lower": -1.0,
        "upper": 3.5,
        "kp": 40.0,
        "kd": 1.0,
    }
    fields.update(kwargs)
    with pytest.raises(ValueError, match=message) as info:
        MotorJoint(**fields)
    assert "'thigh'" in str(info.value)


def test_bad_limits_are_refused() -> None:
    with pytest.raises(ValueError, match="t_max must be finite and > 0"):
        MotorLimits(p_max=12.5, v_max=50, t_max=0)


def test_joint_and_motor_frames_are_inverse() -> None:
    joint = MotorJoint(3, "knee", -2.6, -0.6, kp=1, kd=0.1, sign=-1, zero_offset=-2.6)
    for q in (-2.6, -1.3, -0.6):
        assert joint.to_joint(joint.to_motor(q)) == pytest.approx(q)
    assert joint.to_motor(-2.6) == 0.0 and joint.to_motor(-0.6) == pytest.approx(-2.0)
