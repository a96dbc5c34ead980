"""The robot as a tree of links and joints, built from its description (issue 14).

One chain feeds both the URDF (:mod:`firmware_host.description.urdf`) and the per-joint
``/tf`` frames of the live view and the recording
(:func:`firmware_host.recording.messages.joint_transforms`), so the model Foxglove draws
and the frames that move it cannot disagree.

Conventions are the physics twin's (:mod:`sim_stub.twin.robots`, built from
:func:`sim_stub.geometry.build_legs`): x forward, y left, z up; every link is laid out
in the robot's neutral pose, and a joint at angle q turns its child by q − neutral about
its axis (MuJoCo's hinge ``ref``). A URDF joint turns by q itself, so each joint's fixed
origin carries the turn by −neutral: at q = neutral the child sits as laid out, and the
URDF's joint angles and limits are the robot's own radians (what ``/joint_states``,
``/tick`` and the servos use).

Hexapod (§2.2): per leg a thigh yaw joint at the hip circle turns the coxa, knee and
ankle pitch joints turn the femur and the tibia; the foot is a sphere at the tibia's end.
Quadruped (§2.1): per leg the (held) hip abduction joint about x at the trunk corner,
thigh and knee pitch joints turning the thigh and the shank. Link radii are the twin's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from drivers.mit_can.models import MODELS
from firmware_host.description.model import JointDescription, LegDescription, RobotDescription
from sim_stub.geometry import SHIPPED_BODIES, LegJoints, build_legs
from sim_stub.plant import LegGeometry
from sim_stub.twin.robots import QUAD_KNEE_BEND, QUAD_THIGH_ANGLE

Vector = tuple[float, float, float]
Matrix = npt.NDArray[np.float64]
BASE_LINK = "base_link"

# The twin's capsule radii per link [m] (sim_stub/twin/robots.py).
_RADIUS = {"coxa": 0.012, "femur": 0.01, "tibia": 0.008,
           "hip": 0.04, "thigh": 0.04, "shank": 0.025}


@dataclass(frozen=True)
class Capsule:
    """A rod from ``start`` to ``end`` [m] of ``radius`` [m], in its link's frame."""

    start: Vector
    end: Vector
    radius: float


@dataclass(frozen=True)
class Sphere:
    centre: Vector
    radius: float


@dataclass(frozen=True)
class Box:
    size: Vector  # full extent along x, y, z [m], centred on the link's origin


@dataclass(frozen=True)
class Disc:
    """A cylinder about the link's z axis: the hexapod's plate."""

    radius: float
    thickness: float


Shape = Capsule | Sphere | Box | Disc


@dataclass(frozen=True)
class ChainLink:
    name: str
    shapes: tuple[Shape, ...]


@dataclass(frozen=True, eq=False)
class ChainJoint:
    """A joint of the tree. ``origin`` [m] and ``turn`` (3×3) place the child's frame in
    the parent's at angle 0; ``axis`` is the unit rotation axis in the child's frame.
    ``index`` is the joint's place in the robot's joint vector (layout order); a fixed
    joint (the foot) has no index, no axis and no limits."""

    name: str
    parent: str
    child: str
    origin: Vector
    turn: Matrix
    axis: Vector | None = None
    index: int | None = None
    lower: float = 0.0  # [rad]
    upper: float = 0.0  # [rad]
    effort: float = 0.0  # [N·m]
    velocity: float = 0.0  # [rad/s]

    def rotation(self, angle: float) -> Matrix:
        """The child's orientation in the parent's frame at joint angle ``angle`` [rad]."""
        if self.axis is None:
            return self.turn
        return self.turn @ axis_rotation(self.axis, angle)

    def quaternion(self, angle: float) -> tuple[float, float, float, float]:
        """:meth:`rotation` as a unit quaternion (x, y, z, w), in plain floats: the recorder
        turns a frame per joint 50 times a second, and numpy's per-call overhead on
        3×3 matrices was most of its cost."""
        x1, y1, z1, w1 = self._turn_quaternion
        if self.axis is None:
            return x1, y1, z1, w1
        s = math.sin(angle / 2)
        x2, y2, z2, w2 = self.axis[0] * s, self.axis[1] * s, self.axis[2] * s, math.cos(angle / 2)
        return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)

    @cached_property
    def _turn_quaternion(self) -> tuple[float, float, float, float]:
        return quaternion_of(self.turn)


@dataclass(frozen=True)
class Chain:
    """Links and joints in parent-before-child order, rooted at :data:`BASE_LINK`."""

    robot_id: str
    links: tuple[ChainLink, ...]
    joints: tuple[ChainJoint, ...]

    @property
    def moving(self) -> tuple[ChainJoint, ...]:
        """The joints that move (one per joint of the description)."""
        return tuple(j for j in self.joints if j.index is not None)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The moving joints' names in joint-vector (layout) order."""
        return tuple(j.name for j in sorted(self.moving, key=lambda j: j.index or 0))


def axis_rotation(axis: Sequence[float], angle: float) -> Matrix:
    """Rotation matrix of ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    out: Matrix = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
    return out


def quaternion_of(m: Matrix) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w ≥ 0 (Shepperd's method: from
    the largest of the four, so no component loses precision in a square root)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    k = int(np.argmax([trace, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        r = math.sqrt(1.0 + trace) * 2
        q = ((m[2, 1] - m[1, 2]) / r, (m[0, 2] - m[2, 0]) / r, (m[1, 0] - m[0, 1]) / r, r / 4)
    elif k == 1:
        r = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = (r / 4, (m[0, 1] + m[1, 0]) / r, (m[0, 2] + m[2, 0]) / r, (m[2, 1] - m[1, 2]) / r)
    elif k == 2:
        r = math.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2]) * 2
        q = ((m[0, 1] + m[1, 0]) / r, r / 4, (m[1, 2] + m[2, 1]) / r, (m[0, 2] - m[2, 0]) / r)
    else:
        r = math.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2]) * 2
        q = ((m[0, 2] + m[2, 0]) / r, (m[1, 2] + m[2, 1]) / r, r / 4, (m[1, 0] - m[0, 1]) / r)
    x, y, z, w = (float(v) for v in q)
    return (x, y, z, w) if w >= 0 else (-x, -y, -z, -w)


def rpy_of(m: Matrix) -> Vector:
    """URDF roll, pitch, yaw [rad] of a rotation matrix (R = Rz(yaw)·Ry(pitch)·Rx(roll))."""
    pitch = math.asin(max(-1.0, min(1.0, -m[2, 0])))
    if abs(m[2, 0]) < 1.0 - 1e-12:
        return math.atan2(m[2, 1], m[2, 2]), pitch, math.atan2(m[1, 0], m[0, 0])
    return math.atan2(-m[1, 2], m[1, 1]), pitch, 0.0  # gimbal lock: put the yaw in the roll


def build_chain(description: RobotDescription) -> Chain:
    """The link tree of ``description`` (module docstring)."""
    body = description.body or SHIPPED_BODIES[description.kind]
    index = {j.name: i for i, j in enumerate(description.joints)}
    roles = _roles(description)
    if description.kind == "hexapod":
        base = ChainLink(BASE_LINK, (Disc(body.trunk[0] / 2, body.trunk[2]),))
    else:
        base = ChainLink(BASE_LINK, (Box(body.trunk),))
    links: list[ChainLink] = [base]
    joints: list[ChainJoint] = []
    build = _hexapod_leg if description.kind == "hexapod" else _quadruped_leg
    for geometry in leg_geometries(description):
        leg_links, leg_joints = build(geometry, roles[geometry.name], body.foot_radius)
        links.extend(leg_links)
        joints.extend(_limited(j, roles[geometry.name], index, description) for j in leg_joints)
    return Chain(description.robot_id, tuple(links), tuple(joints))


def leg_geometries(description: RobotDescription) -> tuple[LegGeometry, ...]:
    """The legs of ``description`` as the plant and the twin build them
    (:func:`sim_stub.geometry.build_legs`)."""
    index = {j.name: i for i, j in enumerate(description.joints)}
    roles = _roles(description)
    return build_legs(description.kind, [_leg_joints(leg, roles[leg.name], index)
                                         for leg in description.legs], description.body)


def _roles(description: RobotDescription) -> dict[str, dict[str, JointDescription]]:
    """Per leg, its joints by role."""
    return {leg.name: {j.role: j for j in description.joints if j.leg == leg.name}
            for leg in description.legs}


def _leg_joints(leg: LegDescription, roles: Mapping[str, JointDescription],
                index: Mapping[str, int]) -> LegJoints:
    names = [r for r in ("thigh", "knee", "ankle") if r in roles]
    ankle = roles.get("ankle")
    return LegJoints(
        name=leg.name, side=leg.side, position=leg.position,
        thigh=index[roles["thigh"].name], knee=index[roles["knee"].name],
        ankle=None if ankle is None else index[ankle.name],
        neutral=tuple(roles[r].neutral for r in names),
        direction=tuple(roles[r].direction for r in names),
    )


def _hinge(role: str, parent: str, child: str, origin: Vector, axis: Vector, *,
           neutral: float, mount: Matrix | None = None) -> ChainJoint:
    """A hinge laid out at ``neutral``; its name is replaced by the description's."""
    turn = axis_rotation(axis, -neutral)
    return ChainJoint(role, parent, child, origin,
                      turn if mount is None else mount @ turn, axis)


def _foot(leg: str, parent: str, at: Vector, radius: float) -> tuple[ChainLink, ChainJoint]:
    name = f"{leg}_foot"
    return ChainLink(name, (Sphere((0.0, 0.0, 0.0), radius),)), \
        ChainJoint(f"{leg}_foot_fixed", parent, name, at, np.eye(3))


def _hexapod_leg(leg: LegGeometry, roles: Mapping[str, JointDescription], foot_r: float
                 ) -> tuple[list[ChainLink], list[ChainJoint]]:
    coxa, femur, tibia = leg.segments
    d_thigh, d_knee, d_ankle = leg.direction
    n_thigh, n_knee, n_ankle = leg.neutral
    names = [f"{leg.name}_{s}_link" for s in ("coxa", "femur", "tibia")]
    links = [
        ChainLink(names[0], (Capsule((0, 0, 0), (coxa, 0, 0), _RADIUS["coxa"]),)),
        ChainLink(names[1], (Capsule((0, 0, 0), (femur, 0, 0), _RADIUS["femur"]),)),
        ChainLink(names[2], (Capsule((0, 0, 0), (0, 0, -tibia + foot_r), _RADIUS["tibia"]),)),
    ]
    joints = [
        _hinge("thigh", BASE_LINK, names[0], (*leg.mount, 0.0), (0, 0, leg.side * d_thigh),
               neutral=n_thigh, mount=axis_rotation((0, 0, 1), leg.mount_yaw)),
        _hinge("knee", names[0], names[1], (coxa, 0, 0), (0, -d_knee, 0), neutral=n_knee),
        _hinge("ankle", names[1], names[2], (femur, 0, 0), (0, -d_ankle, 0), neutral=n_ankle),
    ]
    foot_link, foot_joint = _foot(leg.name, names[2], (0, 0, -tibia), foot_r)
    return [*links, foot_link], [*joints, foot_joint]


def _quadruped_leg(leg: LegGeometry, roles: Mapping[str, JointDescription], foot_r: float
                   ) -> tuple[list[ChainLink], list[ChainJoint]]:
    thigh_len, shank_len = leg.segments
    d_thigh, d_knee = leg.direction
    n_thigh, n_knee = leg.neutral
    s, c = math.sin(QUAD_THIGH_ANGLE), math.cos(QUAD_THIGH_ANGLE)
    knee = (-thigh_len * s, 0.0, -thigh_len * c)
    angle = QUAD_THIGH_ANGLE - QUAD_KNEE_BEND  # shank from the vertical at neutral
    foot = (-shank_len * math.sin(angle), 0.0, -shank_len * math.cos(angle))
    thigh_name, shank_name = f"{leg.name}_thigh_link", f"{leg.name}_shank_link"
    links: list[ChainLink] = []
    joints: list[ChainJoint] = []
    parent, origin = BASE_LINK, (*leg.mount, 0.0)
    hip = roles.get("hip")
    if hip is not None:
        hip_name = f"{leg.name}_hip_link"
        links.append(ChainLink(hip_name, (Sphere((0, 0, 0), _RADIUS["hip"]),)))
        joints.append(_hinge("hip", parent, hip_name, origin, (hip.direction, 0, 0),
                             neutral=hip.neutral))
        parent, origin = hip_name, (0.0, 0.0, 0.0)
    links += [ChainLink(thigh_name, (Capsule((0, 0, 0), knee, _RADIUS["thigh"]),)),
              ChainLink(shank_name, (Capsule((0, 0, 0), foot, _RADIUS["shank"]),))]
    joints += [_hinge("thigh", parent, thigh_name, origin, (0, d_thigh, 0), neutral=n_thigh),
               _hinge("knee", thigh_name, shank_name, knee, (0, -d_knee, 0), neutral=n_knee)]
    foot_link, foot_joint = _foot(leg.name, shank_name, foot, foot_r)
    return [*links, foot_link], [*joints, foot_joint]


def _limited(joint: ChainJoint, roles: Mapping[str, JointDescription], index: Mapping[str, int],
             description: RobotDescription) -> ChainJoint:
    """``joint`` (named by its role) as the description's joint of that role, with its
    index, limits, speed and torque; fixed joints as they are."""
    if joint.axis is None:
        return joint
    j = roles[joint.name]
    return ChainJoint(j.name, joint.parent, joint.child, joint.origin, joint.turn, joint.axis,
                      index[j.name], j.lower, j.upper, _torque(j, description), j.max_speed)


def _torque(joint: JointDescription, description: RobotDescription) -> float:
    """The most torque the joint's actuator gives [N·m]: an MIT joint's motor model's
    range, a serial servo's stall torque."""
    bus = next(b for b in description.buses if b.name == joint.bus)
    if bus.type == "mit_can":
        return MODELS[joint.motor_model].t_max
    assert description.servo is not None, "the loader gives every lx224 robot a servo model"
    return description.servo.stall_torque


def link_poses(chain: Chain, positions: Sequence[float]) -> dict[str, tuple[Matrix, Matrix]]:
    """Every link's (rotation, translation) in :data:`BASE_LINK`'s frame for the joint
    vector ``positions`` [rad]: forward kinematics, for tests and tools."""
    poses: dict[str, tuple[Matrix, Matrix]] = {BASE_LINK: (np.eye(3), np.zeros(3))}
    for joint in chain.joints:
        rotation, translation = poses[joint.parent]
        angle = 0.0 if joint.index is None else float(positions[joint.index])
        poses[joint.child] = (rotation @ joint.rotation(angle),
                              translation + rotation @ np.asarray(joint.origin, dtype=float))
    return poses
