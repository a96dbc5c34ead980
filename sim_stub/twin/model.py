"""A compiled physics twin: the MJCF of a robot on a ground, and where its joints live.

:func:`build_twin` writes the MJCF of :mod:`sim_stub.twin.robots` on a ground of
:mod:`sim_stub.twin.ground` from the robot's body and actuators as its description gives
them (:class:`sim_stub.geometry.Body`; the LX-224HV :class:`~sim_stub.geometry.Servo`,
or a :class:`~sim_stub.geometry.PdJoint` per MIT joint), the leg geometry
(:func:`sim_stub.geometry.build_legs`) and the joint limits of the robot's layout,
compiles it, and returns a :class:`TwinModel` that maps the robot's joint vector (every
joint of the layout, in layout order; the quadruped's hip joints are carried but not
driven) to ``qpos`` and ``ctrl`` addresses.

Physics: 2 ms steps with the ``implicitfast`` integrator; gravity −9.81 m/s² along z.
Attitude follows :mod:`sim_stub.plant`: x forward, y left, z up, Z-Y-X Euler angles with
pitch > 0 nose down — what the IMU on the trunk reports.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import numpy.typing as npt

from sim_stub.geometry import (
    HEXAPOD_SERVO,
    QUADRUPED_PD,
    SHIPPED_BODIES,
    Body,
    PdJoint,
    Servo,
)
from sim_stub.plant import LegGeometry
from sim_stub.twin import robots
from sim_stub.twin.ground import Ground, make_ground

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
Kind = Literal["hexapod", "quadruped"]

TIMESTEP = 0.002  # [s]
# Rough ground relief (lowest to highest) per robot: a third of the hexapod's 0.13 m
# tibia would stop it; this is about a tenth of each robot's leg length.
ROUGH_RELIEF = {"hexapod": 0.02, "quadruped": 0.06}  # [m]
FALL_TILT = math.radians(60.0)  # trunk axis from vertical beyond which the robot fell
FALL_HEIGHT = 0.45  # fraction of the stand height below which the trunk lies down
_CLEARANCE = 0.002  # [m] gap left under the lowest point when setting a robot down


@dataclass(frozen=True, eq=False)
class TwinModel:
    """A compiled twin (module docstring). Index arrays are in actuator order."""

    kind: Kind
    legs: tuple[LegGeometry, ...]
    ground: Ground
    model: mujoco.MjModel
    xml: str
    n_joints: int  # length of the robot's joint vector
    joints: IntArray  # joint-vector index of each driven joint
    qpos: IntArray  # its qpos address
    dofs: IntArray  # its qvel address
    ctrl_position: IntArray  # ctrl address of its position target
    ctrl_velocity: IntArray | None  # ctrl address of its velocity target (PD drives)
    foot_geoms: IntArray  # per leg
    foot_sites: IntArray  # per leg
    stand_height: float  # [m] trunk origin above the ground in the neutral pose

    def rest_pose(self, joint_positions: FloatArray) -> FloatArray:
        """``qpos`` with the joints at ``joint_positions`` [rad] (clipped to their
        ranges), the trunk level at the origin, and the lowest corner of the parts'
        bounding boxes ``_CLEARANCE`` above the ground under each part (a tilted capsule's
        box reaches a few millimetres below it, so the robot may drop that far)."""
        q = np.asarray(joint_positions, dtype=float)
        if q.shape != (self.n_joints,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions must be {self.n_joints} finite angles [rad], "
                             f"got shape {q.shape}")
        m = self.model
        data = mujoco.MjData(m)
        qpos = m.qpos0.copy()
        qpos[:7] = (0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0)
        ranges = m.jnt_range[m.dof_jntid[self.dofs]]
        qpos[self.qpos] = np.clip(q[self.joints], ranges[:, 0], ranges[:, 1])
        data.qpos[:] = qpos
        mujoco.mj_kinematics(m, data)
        robot = m.geom_bodyid > 0
        rot = data.geom_xmat[robot].reshape(-1, 3, 3)[:, 2, :]  # world z row of each geom
        centre, half = m.geom_aabb[robot, :3], m.geom_aabb[robot, 3:]
        low = data.geom_xpos[robot, 2] + np.einsum("ij,ij->i", rot, centre) \
            - np.einsum("ij,ij->i", np.abs(rot), half)
        ground = self.ground.height(data.geom_xpos[robot, 0], data.geom_xpos[robot, 1])
        qpos[2] -= float(np.min(low - ground)) - _CLEARANCE
        return qpos


def build_twin(kind: Kind, legs: tuple[LegGeometry, ...],
               limits: Mapping[int, tuple[float, float]], n_joints: int, *,
               body: Body | None = None, actuator: Servo | Mapping[int, PdJoint] | None = None,
               terrain: str = "flat", seed: int = 0, relief: float | None = None) -> TwinModel:
    """Compile the twin of ``kind`` with ``legs`` on ``terrain`` (flat, slope, rough).

    ``limits`` maps each driven joint's index in the joint vector to its (lower, upper)
    range [rad]; ``n_joints`` is the joint vector's length; ``body`` and ``actuator``
    (hexapod: one :class:`Servo` model; quadruped: a :class:`PdJoint` per driven joint
    index) are the description's, by default the shipped robot's; ``seed`` draws the
    rough ground and ``relief`` [m] sets its lowest-to-highest span (default
    ``ROUGH_RELIEF[kind]``); neither changes anything else.
    """
    if kind not in ("hexapod", "quadruped"):
        raise ValueError(f"unknown robot kind {kind!r}; known: hexapod, quadruped")
    if not legs:
        raise ValueError("a twin needs legs")
    driven = [i for leg in legs for i in (leg.thigh, leg.knee, leg.ankle) if i is not None]
    missing = [i for i in driven if i not in limits]
    if missing or len(set(driven)) != len(driven) or max(driven) >= n_joints:
        raise ValueError(f"driven joints {driven} need distinct indices below {n_joints} "
                         f"and limits; missing limits for {missing}")
    body = body or SHIPPED_BODIES[kind]
    servo = HEXAPOD_SERVO if actuator is None else actuator
    drives = dict.fromkeys(driven, QUADRUPED_PD) if actuator is None else actuator
    if kind == "hexapod" and not isinstance(servo, Servo):
        raise ValueError("the hexapod's actuator is one Servo model")
    if kind == "quadruped" and (isinstance(drives, Servo) or any(i not in drives for i in driven)):
        raise ValueError(f"the quadruped needs a PdJoint for every driven joint {driven}")
    ground = make_ground(terrain, seed, ROUGH_RELIEF[kind] if relief is None else relief)
    root = ET.Element("mujoco", model=f"gaitd-{kind}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=f"{TIMESTEP}", integrator="implicitfast")
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    actuators = ET.SubElement(root, "actuator")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    ground.add_to(asset, world)
    if kind == "hexapod" and isinstance(servo, Servo):
        robots.hexagon_mesh(asset, body)
        robots.hexapod(world, actuators, legs, limits, body=body, servo=servo)
    elif kind == "quadruped" and not isinstance(drives, Servo):
        robots.quadruped(world, actuators, legs, limits, body=body, drives=drives)
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode")
    model = mujoco.MjModel.from_xml_string(xml)
    return _index(kind, legs, ground, model, xml=xml, n_joints=n_joints)


def _index(kind: Kind, legs: tuple[LegGeometry, ...], ground: Ground, model: mujoco.MjModel,
           *, xml: str, n_joints: int) -> TwinModel:
    vector_index = {}
    for leg in legs:
        vector_index[f"{leg.name}_thigh"] = leg.thigh
        vector_index[f"{leg.name}_knee"] = leg.knee
        if leg.ankle is not None:
            vector_index[f"{leg.name}_ankle"] = leg.ankle
    names = [model.actuator(a).name for a in range(model.nactuator)]
    jnt = [model.joint(name).id for name in names]
    ctrl = model.actuator_ctrladr.astype(np.intp)
    pd = kind == "quadruped"
    twin = TwinModel(
        kind=kind, legs=legs, ground=ground, model=model, xml=xml, n_joints=n_joints,
        joints=np.array([vector_index[n] for n in names], dtype=np.intp),
        qpos=model.jnt_qposadr[jnt].astype(np.intp),
        dofs=model.jnt_dofadr[jnt].astype(np.intp),
        ctrl_position=ctrl, ctrl_velocity=ctrl + 1 if pd else None,
        foot_geoms=np.array([model.geom(f"{leg.name}_foot").id for leg in legs], dtype=np.intp),
        foot_sites=np.array([model.site(f"{leg.name}_foot").id for leg in legs], dtype=np.intp),
        stand_height=0.0,
    )
    neutral = np.zeros(n_joints)
    for leg in legs:
        idx = (leg.thigh, leg.knee) + ((leg.ankle,) if leg.ankle is not None else ())
        neutral[list(idx)] = leg.neutral
    pose = twin.rest_pose(neutral)
    object.__setattr__(twin, "stand_height", float(pose[2] - ground.height(pose[0], pose[1])))
    return twin


def attitude(quat: FloatArray) -> FloatArray:
    """Roll, pitch, yaw [rad] (Z-Y-X; pitch > 0 nose down) of unit quaternions
    (w, x, y, z), shape (..., 4) → (..., 3)."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    out: FloatArray = np.stack([roll, pitch, yaw], axis=-1)
    return out


def forward_speed(quat: FloatArray, velocity: FloatArray) -> FloatArray:
    """Trunk velocity along its own x axis [m/s]; ``velocity`` is the free joint's world
    linear velocity, shape (..., 3)."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
    axis = np.stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)],
                    axis=-1)
    out: FloatArray = np.einsum("...i,...i->...", axis, velocity)
    return out


def fallen(twin: TwinModel, qpos: FloatArray) -> npt.NDArray[np.bool_]:
    """True where the trunk is tilted past ``FALL_TILT`` or lies below ``FALL_HEIGHT``
    of the stand height; ``qpos`` shape (..., nq)."""
    q = np.asarray(qpos, dtype=float)
    x, y = q[..., 4], q[..., 5]
    up = 1.0 - 2.0 * (x * x + y * y)  # world z of the trunk's z axis
    height = q[..., 2] - twin.ground.height(q[..., 0], q[..., 1])
    out: npt.NDArray[np.bool_] = (up < math.cos(FALL_TILT)) \
        | (height < FALL_HEIGHT * twin.stand_height)
    return out
