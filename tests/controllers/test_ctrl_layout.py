"""Robot layouts: the paper's two robots, and validation that names the bad field."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers.layout import (
    JointLimits,
    JointSpec,
    LegSpec,
    RobotLayout,
    hexapod_layout,
    quadruped_layout,
)

THIGH = JointSpec("FL_thigh", "FL", "thigh", 1.2, 1.0, 0.0952, -1.0, 3.5, 8.0)


def test_quadruped_matches_the_paper() -> None:
    layout = quadruped_layout()
    assert layout.leg_names == ("FL", "FR", "RL", "RR")
    assert len(layout.joints) == 12
    for joint in layout.joints:
        if joint.role == "thigh":
            assert (joint.lower, joint.upper, joint.neutral) == (-1.0, 3.5, 1.2)  # Table VIII
        if joint.role == "knee":
            assert (joint.lower, joint.upper, joint.neutral) == (-2.6, -0.6, -2.0)
            assert joint.direction == -1.0  # a lift turns the knee negative (Fig. 25b)
    assert sum(j.role != "hip" for j in layout.joints) == 8  # driven joints


def test_hexapod_matches_the_paper() -> None:
    layout = hexapod_layout()
    assert layout.leg_names == ("FL", "ML", "RL", "FR", "MR", "RR")  # Table XI order
    assert len(layout.joints) == 18
    for joint in layout.joints:
        assert -2 * math.pi / 3 <= joint.lower < joint.neutral < joint.upper <= 2 * math.pi / 3
        if joint.role == "thigh":
            side = layout.legs[layout.leg_index(joint.leg)].side
            assert joint.direction == (1.0 if side == "left" else -1.0)  # §5.1.2 flip


@pytest.mark.parametrize("changes, match", [
    ({"role": "elbow"}, "role must be one of"),
    ({"direction": 0.5}, "direction must be"),
    ({"scale": 0.0}, "scale must be > 0"),
    ({"lower": 4.0}, r"lower \(4.0\) must be < upper"),
    ({"neutral": 5.0}, "neutral .* must lie in"),
    ({"max_speed": -1.0}, "max_speed must be > 0"),
    ({"upper": math.nan}, "upper must be a finite number"),
    ({"name": ""}, "name must be a non-empty string"),
])
def test_joint_validation_names_the_field(changes: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        replace(THIGH, **changes)  # type: ignore[arg-type]


@pytest.mark.parametrize("changes, match", [
    ({"side": "up"}, "side must be one of"),
    ({"position": "middle-ish"}, "position must be one of"),
])
def test_leg_validation_names_the_field(changes: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        replace(LegSpec("FL", "left", "front"), **changes)  # type: ignore[arg-type]


def test_layout_validation() -> None:
    legs = (LegSpec("FL", "left", "front"), LegSpec("FR", "right", "front"))
    fr = replace(THIGH, name="FR_thigh", leg="FR")
    assert RobotLayout(legs, (THIGH, fr)).joint_names == ("FL_thigh", "FR_thigh")
    cases = [
        ((), (THIGH,), "legs must be a non-empty tuple"),
        (legs, [THIGH, fr], "joints must be a non-empty tuple"),
        ((legs[0], legs[0]), (THIGH,), "duplicate leg names"),
        (legs, (THIGH, THIGH), "duplicate joint names"),
        (legs, (THIGH, replace(fr, leg="XX")), "names leg 'XX'"),
        (legs, (THIGH, fr, replace(THIGH, name="FL_t2")), "two thigh joints"),
        (legs, (THIGH, replace(fr, role="knee")), "leg 'FR' has no thigh joint"),
    ]
    for legs_, joints, match in cases:
        with pytest.raises(ValueError, match=match):
            RobotLayout(legs_, joints)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown leg 'XX'"):
        RobotLayout(legs, (THIGH, fr)).leg_index("XX")
    with pytest.raises(ValueError, match="not a numeric joint field"):
        RobotLayout(legs, (THIGH, fr)).joint_array("role")


def test_joint_limits_are_built_once_per_layout_and_cannot_be_changed() -> None:
    layout = hexapod_layout()
    limits = layout.limits
    assert layout.limits is limits  # the controllers and the safety stage share this one
    np.testing.assert_array_equal(limits.lower, layout.joint_array("lower"))
    np.testing.assert_array_equal(limits.max_speed, layout.joint_array("max_speed"))
    with pytest.raises(ValueError, match="read-only"):
        limits.upper[0] = 10.0


def test_joint_limits_clamp_targets_and_hold_no_feed_forward_into_a_limit() -> None:
    limits = JointLimits(np.array([-1.0, 0.0]), np.array([1.0, 2.0]), np.array([3.0, 3.0]))
    velocity = np.array([[0.5, -0.5], [0.5, 0.5]])
    position = limits.clamp_targets(np.array([[2.0, 1.0], [0.0, -1.0]]), velocity)
    np.testing.assert_array_equal(position, [[1.0, 1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(velocity, [[0.0, -0.5], [0.5, 0.0]])


@pytest.mark.parametrize("lower, upper, speed, match", [
    ([0.0, math.nan], [1.0, 1.0], [1.0, 1.0], "finite with lower < upper"),
    ([0.0, 1.0], [1.0, 1.0], [1.0, 1.0], "finite with lower < upper"),
    ([0.0, 0.0], [1.0, 1.0], [1.0, 0.0], "max_speed must be positive"),
    ([0.0, 0.0], [1.0, 1.0], [1.0], "three \\(n_joints,\\) arrays"),
])
def test_bad_joint_limits_are_refused(lower: list[float], upper: list[float],
                                      speed: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        JointLimits(np.array(lower), np.array(upper), np.array(speed))
