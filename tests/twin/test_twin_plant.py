"""TwinPlant, the twin behind the simulation's Plant interface: stands, keeps time, refuses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibration.episode import layout_of, twin_of
from sim_stub.plant import JointDrives, Plant
from sim_stub.twin.model import TIMESTEP
from sim_stub.twin.plant import TwinPlant


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
@pytest.mark.parametrize("terrain", ["flat", "rough"])
def test_it_stands_level_in_the_neutral_pose(robot: str, terrain: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    twin = twin_of(robot, layout, terrain=terrain, seed=11)  # type: ignore[arg-type]
    twin_plant = TwinPlant(twin)
    plant: Plant = twin_plant  # it is the simulation's Plant
    q = layout.joint_array("neutral")
    for _ in range(200):
        state = plant.step(0.01, q)
    assert sum(state.support) >= (len(twin.legs) if terrain == "flat" else 3)
    assert abs(state.roll) < 0.05 and abs(state.pitch) < 0.05
    assert abs(state.forward_speed) < 0.01
    assert state.z - float(twin.ground.height(state.x, state.y)) > 0.9 * twin.stand_height
    assert not twin_plant.fell


def test_physics_time_follows_the_callers_time_in_whole_steps() -> None:
    layout = layout_of("hexapod")
    plant = TwinPlant(twin_of("hexapod", layout))
    q = layout.joint_array("neutral")
    elapsed = 0.0
    rng = np.random.default_rng(2)
    for dt in rng.uniform(0.0, 0.013, 300):
        plant.step(float(dt), q)
        elapsed += float(dt)
        assert elapsed - TIMESTEP < plant.time <= elapsed + 1e-9


@pytest.mark.parametrize(("robot", "knee", "leg"), [("hexapod", 0.3, "ML"),
                                                    ("quadruped", -2.3, "FL")])
def test_joints_follow_their_targets(robot: str, knee: float, leg: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    plant = TwinPlant(twin_of(robot, layout))  # type: ignore[arg-type]
    q = layout.joint_array("neutral")
    plant.step(0.01, q)
    lifted = q.copy()
    lifted[layout.joint_names.index(f"{leg}_knee")] = knee  # knee signal +0.3: lift the leg
    for _ in range(100):
        state = plant.step(0.01, lifted)
    assert plant.joint_positions[layout.joint_names.index(f"{leg}_knee")] == pytest.approx(
        knee, abs=0.05)
    if robot == "hexapod":  # five legs still stand; a quadruped tips onto the lifted leg
        assert state.support[layout.leg_index(leg)] is False
        assert sum(state.support) == 5


def test_the_first_step_sets_the_robot_down_in_the_pose_it_is_handed() -> None:
    layout = layout_of("hexapod")
    twin = twin_of("hexapod", layout)
    folded = 0.3 * layout.joint_array("lower")  # as gaitd sim powers up
    plant = TwinPlant(twin)
    state = plant.step(0.0, folded)
    np.testing.assert_allclose(plant.joint_positions, folded, atol=1e-12)
    assert 0.0 < state.z < twin.stand_height


@pytest.mark.parametrize(("dt", "q", "match"), [
    (float("nan"), np.zeros(18), "dt must be"),
    (-0.01, np.zeros(18), "dt must be"),
    (0.01, np.zeros(17), "18 finite angles"),
    (0.01, np.full(18, np.inf), "18 finite angles"),
])
def test_bad_steps_are_refused_and_nothing_changes(dt: float, q: np.ndarray, match: str) -> None:
    layout = layout_of("hexapod")
    plant = TwinPlant(twin_of("hexapod", layout))
    plant.step(0.1, layout.joint_array("neutral"))
    before, time = plant.state, plant.time
    with pytest.raises(ValueError, match=match):
        plant.step(dt, q)
    assert plant.state == before and plant.time == time


def _quadruped_driven(kp: float, kd: float) -> tuple[TwinPlant, JointDrives, np.ndarray]:
    layout = layout_of("quadruped")
    plant = TwinPlant(twin_of("quadruped", layout))
    q = layout.joint_array("neutral")
    plant.place(q)
    n = q.size
    drives = JointDrives(q, np.zeros(n), np.full(n, kp), np.full(n, kd), np.zeros(n))
    return plant, drives, q


def _knee_give(kp: float) -> np.ndarray:
    """How far each knee sits below its target, standing under PD gains ``kp``, kd 35."""
    plant, drives, q = _quadruped_driven(kp, 35.0)
    for _ in range(300):
        state = plant.drive(0.01, drives)
    assert not plant.fell and abs(state.pitch) < 0.05
    assert np.all(np.abs(plant.joint_velocities) < 0.05)  # at rest
    knees = [i for i, name in enumerate(layout_of("quadruped").joint_names)
             if name.endswith("_knee")]
    give: np.ndarray = q[knees] - plant.joint_positions[knees]
    return give


def test_a_driven_joint_gives_under_the_load_as_its_gains_say() -> None:
    # The motor is the joint: a standing knee carries the body with the torque its PD
    # makes, so it sits below its target by that torque over kp (docs/twin.md: 0.012 rad
    # at kp 2000), four times as far at a quarter of the stiffness.
    stiff, soft = _knee_give(2000.0), _knee_give(500.0)
    assert np.all(stiff > 0.008), stiff
    np.testing.assert_allclose(soft / stiff, 4.0, rtol=0.15)


def test_a_joint_whose_motor_has_no_gains_lets_the_body_down() -> None:
    plant, drives, _ = _quadruped_driven(2000.0, 35.0)
    for _ in range(100):
        standing = plant.drive(0.01, drives)
    n = drives.kp.size
    limp = JointDrives(drives.position, drives.velocity, np.zeros(n), np.zeros(n), np.zeros(n))
    for _ in range(200):
        lying = plant.drive(0.01, limp)
    assert lying.z < 0.6 * standing.z


@pytest.mark.parametrize(("field", "value", "match"), [
    ("kp", np.full(12, np.nan), "drive kp must be 12 finite numbers"),
    ("position", np.zeros(11), "drive position must be 12 finite numbers"),
])
def test_bad_drives_are_refused_and_nothing_changes(field: str, value: np.ndarray,
                                                    match: str) -> None:
    plant, drives, _ = _quadruped_driven(2000.0, 35.0)
    plant.drive(0.1, drives)
    before, time = plant.state, plant.time
    gains = plant.twin.model.actuator_biasprm.copy()
    with pytest.raises(ValueError, match=match):
        plant.drive(0.01, replace(drives, **{field: value}))
    assert plant.state == before and plant.time == time
    np.testing.assert_array_equal(plant.twin.model.actuator_biasprm, gains)


def test_servo_twins_and_unplaced_robots_cannot_be_driven() -> None:
    layout = layout_of("hexapod")
    hexapod = TwinPlant(twin_of("hexapod", layout))
    n = layout.joint_array("neutral").size
    zeros = JointDrives(*(np.zeros(n) for _ in range(5)))
    with pytest.raises(ValueError, match="no PD drives"):
        hexapod.drive(0.01, zeros)
    quadruped = TwinPlant(twin_of("quadruped", layout_of("quadruped")))
    with pytest.raises(RuntimeError, match="place"):
        quadruped.drive(0.01, JointDrives(*(np.zeros(12) for _ in range(5))))
