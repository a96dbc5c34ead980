"""The rotation helpers of the link tree are exact, near half turns too (issue 14)."""

from __future__ import annotations

import math

import numpy as np

from firmware_host.description.kinematics import (
    axis_rotation,
    build_chain,
    quaternion_of,
    rpy_of,
)
from firmware_host.description.load import load_description, shipped_description_path


def test_quaternion_of_a_rotation_is_its_axis_and_half_angle() -> None:
    rng = np.random.default_rng(7)
    for angle in [*rng.uniform(-math.pi, math.pi, 40), math.pi, -math.pi + 1e-9, 1e-12, 0.0]:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        want = np.array([*(axis * math.sin(angle / 2)), math.cos(angle / 2)])
        got = np.array(quaternion_of(axis_rotation(tuple(axis), angle)))
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-12, angle


def test_rpy_of_rebuilds_the_matrix() -> None:
    rng = np.random.default_rng(8)
    for _ in range(40):
        axis = rng.normal(size=3)
        m = axis_rotation(tuple(axis / np.linalg.norm(axis)), rng.uniform(-3, 3))
        roll, pitch, yaw = rpy_of(m)
        rebuilt = (axis_rotation((0, 0, 1), yaw) @ axis_rotation((0, 1, 0), pitch)
                   @ axis_rotation((1, 0, 0), roll))
        np.testing.assert_allclose(rebuilt, m, atol=1e-12)


def test_a_joints_quaternion_is_its_rotation_matrix() -> None:
    for robot in ("hexapod", "quadruped"):
        chain = build_chain(load_description(shipped_description_path(robot)))
        for joint in chain.moving:
            for angle in np.linspace(-3.0, 3.0, 13):
                got = np.array(joint.quaternion(angle))
                want = np.array(quaternion_of(joint.rotation(angle)))
                assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-12
