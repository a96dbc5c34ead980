"""The kinematic plant: stance feet rest on the terrain and push the body along."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_stub.geometry import LegJoints, build_legs
from sim_stub.plant import KinematicPlant, LegGeometry, foot_position
from sim_stub.terrain import SlopeDevice

HEX_LEGS = [
    ("FL", "left", "front"),
    ("ML", "left", "middle"),
    ("RL", "left", "rear"),
    ("FR", "right", "front"),
    ("MR", "right", "middle"),
    ("RR", "right", "rear"),
]


def hexapod() -> tuple[tuple[LegGeometry, ...], np.ndarray]:
    legs = [
        LegJoints(
            n,
            s,
            p,
            3 * i,
            3 * i + 1,
            3 * i + 2,
            (0.0, 0.0, 0.0),
            (1.0 if s == "left" else -1.0, 1.0, 1.0),
        )
        for i, (n, s, p) in enumerate(HEX_LEGS)
    ]
    return build_legs("hexapod", legs), np.zeros(18)


def quadruped() -> tuple[tuple[LegGeometry, ...], np.ndarray]:
    names = [
        ("FL", "left", "front"),
        ("FR", "right", "front"),
        ("RL", "left", "rear"),
        ("RR", "right", "rear"),
    ]
    legs = [
        LegJoints(n, s, p, 2 * i, 2 * i + 1, None, (1.2, -2.0), (1.0, -1.0))
        for i, (n, s, p) in enumerate(names)
    ]
    return build_legs("quadruped", legs), np.tile([1.2, -2.0], 4)


def test_neutral_pose_stands_level_on_flat_ground() -> None:
    for geometry, q in (hexapod(), quadruped()):
        plant = KinematicPlant(geometry)
        state = plant.step(0.01, q)
        assert all(state.support)
        assert state.roll == pytest.approx(0.0, abs=1e-12)
        assert state.pitch == pytest.approx(0.0, abs=1e-12)
        assert state.z > 0.1


def test_quadruped_foot_is_under_the_hip_at_neutral() -> None:
    geometry, q = quadruped()
    x, y, z = foot_position(geometry[0], q)
    assert (x, y) == pytest.approx(geometry[0].mount)
    assert z == pytest.approx(-0.578, abs=1e-3)


def test_positive_knee_signal_lifts_the_foot() -> None:
    for geometry, q in (hexapod(), quadruped()):
        leg = geometry[0]
        lifted = q.copy()
        lifted[leg.knee] += 0.3 * leg.direction[1]
        assert foot_position(leg, lifted)[2] > foot_position(leg, q)[2] + 0.01


def test_upslope_pitches_the_nose_up() -> None:
    # a ramp long enough that every foot of either robot stands on it
    slope = SlopeDevice(start=-1.0, ramp_length=3.0)
    for geometry, q in (hexapod(), quadruped()):
        state = KinematicPlant(geometry, slope).step(0.01, q)
        assert state.pitch == pytest.approx(-math.radians(11.0), abs=1e-6)
        assert state.roll == pytest.approx(0.0, abs=1e-9)


def test_stance_feet_pushing_back_move_the_body_forward() -> None:
    geometry, q = hexapod()
    plant = KinematicPlant(geometry)
    tripod_a = [0, 2, 4]  # FL, RL, MR carry the body
    swing = q.copy()
    for i in range(6):
        if i not in tripod_a:
            swing[3 * i + 1] = 0.4  # lift the other tripod
    plant.step(0.01, swing)
    for k in range(1, 21):
        pushed = swing.copy()
        for i in tripod_a:
            # signal +0.01·k on every stance leg: the foot moves backward
            pushed[3 * i] = 0.01 * k * geometry[i].direction[0]
        state = plant.step(0.01, pushed)
    assert state.support == (True, False, True, False, True, False)
    # 0.2 rad of yaw at ~0.2 m reach moves the feet ~0.04 m, about half of it along x at
    # the 30°/150° legs; one tripod is lopsided (two left legs), hence a little yaw.
    assert state.x > 0.01
    assert abs(state.y) < 0.01 and abs(state.yaw) < 0.05
    assert state.forward_speed > 0.0
