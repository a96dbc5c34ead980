"""The twin's MJCF: kinematics, joints and actuators agree with the layouts and the paper."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from calibration.episode import layout_of, twin_of
from sim_stub.geometry import HEXAPOD_SERVO, QUADRUPED_PD
from sim_stub.plant import foot_position
from sim_stub.terrain import SlopeDevice
from sim_stub.twin.ground import make_ground
from sim_stub.twin.model import ROUGH_RELIEF, TwinModel, attitude, build_twin, fallen

ROBOTS = ("hexapod", "quadruped")


def _at_origin(twin: TwinModel, q: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(twin.model)
    data.qpos[:7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    data.qpos[twin.qpos] = q[twin.joints]
    mujoco.mj_kinematics(twin.model, data)
    return data


@pytest.mark.parametrize("robot", ROBOTS)
def test_feet_sit_where_the_plant_kinematics_put_them(robot: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    twin = twin_of(robot, layout)  # type: ignore[arg-type]
    lower, upper = layout.joint_array("lower"), layout.joint_array("upper")
    neutral = layout.joint_array("neutral")
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(lower, upper)
        q[[i for i, j in enumerate(layout.joints) if j.role == "hip"]] = 0.0  # held, rigid
        data = _at_origin(twin, q)
        for leg, site in zip(twin.legs, twin.foot_sites, strict=True):
            np.testing.assert_allclose(data.site_xpos[site], foot_position(leg, q), atol=1e-9)
    data = _at_origin(twin, neutral)
    lowest = min(data.site_xpos[s][2] for s in twin.foot_sites)
    assert all(data.site_xpos[s][2] == pytest.approx(lowest) for s in twin.foot_sites)


@pytest.mark.parametrize("robot", ROBOTS)
def test_joint_ranges_and_neutral_pose_match_the_layout(robot: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    twin = twin_of(robot, layout)  # type: ignore[arg-type]
    m = twin.model
    driven = [j for j in layout.joints if j.role != "hip"]
    assert sorted(twin.joints.tolist()) == [layout.joint_names.index(j.name) for j in driven]
    for spec in driven:
        joint = m.joint(spec.name)
        assert tuple(joint.range) == (spec.lower, spec.upper)
        assert m.qpos0[joint.qposadr[0]] == spec.neutral
        assert joint.limited[0] == 1
    # The actuators target the same joints, in the same order as the index arrays.
    for a, qadr in enumerate(twin.qpos):
        assert m.jnt_qposadr[m.actuator_trnid[a, 0]] == qadr


def test_hexapod_servos_give_at_most_stall_torque_and_speed() -> None:
    twin = twin_of("hexapod", layout_of("hexapod"))
    m, d = twin.model, mujoco.MjData(twin.model)
    m.opt.gravity[:] = 0.0  # the robot floats: only the servo moves the leg
    d.qpos[:] = twin.rest_pose(np.zeros(18))
    d.qpos[2] += 1.0
    a = m.actuator("FL_thigh").id
    dof = m.jnt_dofadr[m.actuator_trnid[a, 0]]
    d.ctrl[m.actuator_ctrladr[a]] = 0.8  # a full-range step
    force, speed = [], []
    for _ in range(150):
        mujoco.mj_step(m, d)
        force.append(d.actuator_force[a])
        speed.append(d.qvel[dof])
    drive = HEXAPOD_SERVO
    assert max(np.abs(force)) <= drive.stall_torque * 1.001
    assert max(np.abs(force)) > 0.95 * drive.stall_torque  # the step saturates it
    assert 0.8 * drive.no_load_speed < max(speed) <= drive.no_load_speed * 1.01
    assert d.qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]] == pytest.approx(0.8, abs=0.02)


def test_quadruped_pd_drives_are_torque_limited() -> None:
    twin = twin_of("quadruped", layout_of("quadruped"))
    m, d = twin.model, mujoco.MjData(twin.model)
    d.qpos[:] = twin.rest_pose(layout_of("quadruped").joint_array("neutral"))
    mujoco.mj_forward(m, d)
    d.ctrl[twin.ctrl_position] = d.qpos[twin.qpos]
    a = m.actuator("FL_knee").id
    d.ctrl[m.actuator_ctrladr[a]] = -0.6  # 1.4 rad away: kp·error ≫ the limit
    peak = 0.0
    for _ in range(50):
        mujoco.mj_step(m, d)
        peak = max(peak, abs(d.actuator_force[a]))
    assert peak == pytest.approx(QUADRUPED_PD.torque_limit)
    assert m.body_subtreemass[m.body("trunk").id] == pytest.approx(50.0)  # Table VIII


def test_attitude_is_z_y_x_with_pitch_positive_nose_down() -> None:
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform([-1, -1.2, -3], [1, 1.2, 3], (20, 3)):
        quat = np.zeros(4)
        parts = []
        for axis, angle in ((2, yaw), (1, pitch), (0, roll)):
            q = np.zeros(4)
            mujoco.mju_axisAngle2Quat(q, np.eye(3)[axis], angle)
            parts.append(q)
        mujoco.mju_mulQuat(quat, parts[0], parts[1])
        mujoco.mju_mulQuat(quat, quat.copy(), parts[2])
        np.testing.assert_allclose(attitude(quat), (roll, pitch, yaw), atol=1e-12)
    nose = np.zeros(3)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([0.0, 1.0, 0.0]), 0.3)
    mujoco.mju_rotVecQuat(nose, np.array([1.0, 0.0, 0.0]), quat)
    assert attitude(quat)[1] == pytest.approx(0.3) and nose[2] < 0.0


def test_a_tipped_or_collapsed_trunk_counts_as_fallen() -> None:
    twin = twin_of("hexapod", layout_of("hexapod"))
    standing = twin.rest_pose(np.zeros(18))
    assert not fallen(twin, standing)
    tipped = standing.copy()
    tipped[3:7] = (math.cos(0.6), math.sin(0.6), 0.0, 0.0)  # 69° of roll
    lying = standing.copy()
    lying[2] = 0.3 * twin.stand_height
    assert fallen(twin, np.stack([tipped, lying])).tolist() == [True, True]


def _ray_height(twin: TwinModel, x: float, y: float) -> float:
    data = mujoco.MjData(twin.model)
    mujoco.mj_forward(twin.model, data)
    geom = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(twin.model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, twin.model.body("trunk").id, geom)
    return 2.0 - float(dist)


def test_slope_device_geometry_is_fig_17() -> None:
    twin = twin_of("quadruped", layout_of("quadruped"), terrain="slope")
    device = SlopeDevice()
    assert device.platform_height == pytest.approx(0.13, abs=0.005)  # Fig. 17: 0.13 m
    for x in np.linspace(-0.5, 3.5, 41):
        for y in (-1.5, 0.0, 1.5):
            assert _ray_height(twin, x, y) == pytest.approx(device.height(x), abs=1e-6)
            assert twin.ground.height(x, y) == pytest.approx(device.height(x), abs=1e-12)


def test_rough_ground_is_drawn_from_its_seed() -> None:
    one, again, other = (make_ground("rough", s, 0.05) for s in (1, 1, 2))
    assert one.heights is not None and again.heights is not None and other.heights is not None
    np.testing.assert_array_equal(one.heights, again.heights)
    assert not np.array_equal(one.heights, other.heights)
    assert np.ptp(one.heights) == pytest.approx(0.05)
    twin = twin_of("hexapod", layout_of("hexapod"), terrain="rough", seed=5)
    assert twin.ground.heights is not None
    assert np.ptp(twin.ground.heights) == pytest.approx(ROUGH_RELIEF["hexapod"])
    for x, y in ((0.0, 0.0), (0.35, -0.2), (-1.0, 0.6)):  # grid nodes: the mesh is exact
        assert _ray_height(twin, x, y) == pytest.approx(twin.ground.height(x, y), abs=1e-6)


def test_bad_models_are_refused() -> None:
    layout = layout_of("hexapod")
    twin = twin_of("hexapod", layout)
    limits = {i: (j.lower, j.upper) for i, j in enumerate(layout.joints)}
    with pytest.raises(ValueError, match="unknown robot kind"):
        build_twin("biped", twin.legs, limits, 18)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="missing limits for \\[0\\]"):
        build_twin("hexapod", twin.legs, {k: v for k, v in limits.items() if k}, 18)
    with pytest.raises(ValueError, match="below 12"):
        build_twin("hexapod", twin.legs, limits, 12)
    with pytest.raises(ValueError, match="unknown terrain 'moon'"):
        build_twin("hexapod", twin.legs, limits, 18, terrain="moon")
    with pytest.raises(ValueError, match="relief > 0"):
        make_ground("rough", 0, 0.0)
    with pytest.raises(ValueError, match="18 finite angles"):
        twin.rest_pose(np.zeros(17))
