"""A robot as the controller sees it: legs, joints, roles and joint scaling (docs/design.md §3, §4).

The service builds a :class:`RobotLayout` from its TOML description; the factories
:func:`hexapod_layout` and :func:`quadruped_layout` are the paper's two robots and the
defaults those descriptions mirror.

Joint scaling ("PD scaling", §4 / Fig. 8): a joint's target is
``neutral + direction · (scale · signal)`` where ``signal`` is the leg's CPG signal for
that role in CPG units (thigh: Eq. 1/4 output, knee: Eq. 5, ankle: Eq. 6). In that signal
space a positive thigh signal moves the foot backward (support, §3.3) and a positive knee
or ankle signal lifts the foot. Joints of role ``"hip"`` (quadruped abduction) are held
at ``neutral``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

Role = Literal["hip", "thigh", "knee", "ankle"]
Side = Literal["left", "right"]
Position = Literal["front", "middle", "rear"]

ROLES: tuple[str, ...] = get_args(Role)
SIDES: tuple[str, ...] = get_args(Side)
POSITIONS: tuple[str, ...] = get_args(Position)


def _finite(owner: str, field: str, value: float) -> None:
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{owner}: {field} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class LegSpec:
    """One leg: its name and where it sits on the body (signs of Eq. 12 come from here)."""

    name: str
    side: Side
    position: Position

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"LegSpec: name must be a non-empty string, got {self.name!r}")
        if self.side not in SIDES:
            raise ValueError(f"LegSpec {self.name!r}: side must be one of {SIDES}, "
                             f"got {self.side!r}")
        if self.position not in POSITIONS:
            raise ValueError(f"LegSpec {self.name!r}: position must be one of {POSITIONS}, "
                             f"got {self.position!r}")


@dataclass(frozen=True)
class JointSpec:
    """One driven joint.

    Units: ``neutral``, ``lower``, ``upper`` in joint radians; ``direction`` is ±1;
    ``scale`` in radians per CPG unit; ``max_speed`` in rad/s (the fastest the actuator
    follows, used by the service's slew limit and by the transition tests).
    """

    name: str
    leg: str
    role: Role
    neutral: float
    direction: float
    scale: float
    lower: float
    upper: float
    max_speed: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"JointSpec: name must be a non-empty string, got {self.name!r}")
        owner = f"JointSpec {self.name!r}"
        if self.role not in ROLES:
            raise ValueError(f"{owner}: role must be one of {ROLES}, got {self.role!r}")
        for field in ("neutral", "direction", "scale", "lower", "upper", "max_speed"):
            _finite(owner, field, getattr(self, field))
        if self.direction not in (1.0, -1.0):
            raise ValueError(f"{owner}: direction must be +1 or -1, got {self.direction!r}")
        if self.scale <= 0.0:
            raise ValueError(f"{owner}: scale must be > 0 rad per CPG unit, got {self.scale}")
        if not self.lower < self.upper:
            raise ValueError(f"{owner}: lower ({self.lower}) must be < upper ({self.upper})")
        if not self.lower <= self.neutral <= self.upper:
            raise ValueError(f"{owner}: neutral ({self.neutral}) must lie in "
                             f"[lower, upper] = [{self.lower}, {self.upper}]")
        if self.max_speed <= 0.0:
            raise ValueError(f"{owner}: max_speed must be > 0 rad/s, got {self.max_speed}")


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Where each joint may go and how fast: ``lower``, ``upper`` [rad] and ``max_speed``
    [rad/s], (n_joints,) read-only arrays in joint order.

    One object per robot, built once from its description (:attr:`RobotLayout.limits`)
    and shared by the controllers and the service's safety stage (docs/design.md §3)."""

    lower: FloatArray
    upper: FloatArray
    max_speed: FloatArray

    def __post_init__(self) -> None:
        arrays = [np.array(getattr(self, f), dtype=float) for f in ("lower", "upper",
                                                                   "max_speed")]
        lower, upper, speed = arrays
        if not (lower.ndim == 1 and lower.shape == upper.shape == speed.shape):
            raise ValueError("joint limits must be three (n_joints,) arrays")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
                and np.all(lower < upper)):
            raise ValueError("joint limits must be finite with lower < upper")
        if not np.all(speed > 0):
            raise ValueError("max_speed must be positive for every joint")
        for name, array in zip(("lower", "upper", "max_speed"), arrays, strict=True):
            array.flags.writeable = False
            object.__setattr__(self, name, array)

    @classmethod
    def of(cls, joints: Sequence[JointSpec]) -> JointLimits:
        return cls(np.array([j.lower for j in joints]), np.array([j.upper for j in joints]),
                   np.array([j.max_speed for j in joints]))

    def clamp(self, position: FloatArray) -> FloatArray:
        """``position`` [rad], (..., n_joints), clamped into [lower, upper] (a new array)."""
        clamped: FloatArray = np.minimum(np.maximum(position, self.lower), self.upper)
        return clamped

    def clamp_targets(self, position: FloatArray, velocity: FloatArray) -> FloatArray:
        """A controller's targets clamped into the limits, with the feed-forward
        ``velocity`` zeroed (in place) wherever a position was clamped: none into a limit."""
        clamped = self.clamp(position)
        velocity *= clamped == position
        return clamped


@dataclass(frozen=True)
class RobotLayout:
    """Legs and joints in the order the controller reports them.

    Leg order is the order of ``legs`` (per-leg telemetry arrays); joint order is the
    order of ``joints`` (joint target arrays). Every leg has exactly one thigh and at most
    one hip, knee and ankle.
    """

    legs: tuple[LegSpec, ...]
    joints: tuple[JointSpec, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.legs, tuple) or not self.legs:
            raise ValueError("RobotLayout: legs must be a non-empty tuple of LegSpec")
        if not isinstance(self.joints, tuple) or not self.joints:
            raise ValueError("RobotLayout: joints must be a non-empty tuple of JointSpec")
        if not all(isinstance(leg, LegSpec) for leg in self.legs):
            raise ValueError("RobotLayout: legs must contain LegSpec objects only")
        if not all(isinstance(joint, JointSpec) for joint in self.joints):
            raise ValueError("RobotLayout: joints must contain JointSpec objects only")
        names = [leg.name for leg in self.legs]
        if len(set(names)) != len(names):
            raise ValueError(f"RobotLayout: legs: duplicate leg names in {names}")
        joint_names = [joint.name for joint in self.joints]
        if len(set(joint_names)) != len(joint_names):
            raise ValueError(f"RobotLayout: joints: duplicate joint names in {joint_names}")
        roles: dict[tuple[str, str], str] = {}
        for joint in self.joints:
            if joint.leg not in names:
                raise ValueError(f"RobotLayout: joints: {joint.name!r} names leg "
                                 f"{joint.leg!r}, known legs: {names}")
            key = (joint.leg, joint.role)
            if key in roles:
                raise ValueError(f"RobotLayout: joints: leg {joint.leg!r} has two "
                                 f"{joint.role} joints ({roles[key]!r}, {joint.name!r})")
            roles[key] = joint.name
        for name in names:
            if (name, "thigh") not in roles:
                raise ValueError(f"RobotLayout: joints: leg {name!r} has no thigh joint")

    @property
    def leg_names(self) -> tuple[str, ...]:
        return tuple(leg.name for leg in self.legs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(joint.name for joint in self.joints)

    def leg_index(self, name: str) -> int:
        """Position of leg ``name`` in :attr:`legs`; ValueError if there is none."""
        for i, leg in enumerate(self.legs):
            if leg.name == name:
                return i
        raise ValueError(f"unknown leg {name!r}; legs: {', '.join(self.leg_names)}")

    @cached_property
    def limits(self) -> JointLimits:
        """The joints' limits, built once per layout."""
        return JointLimits.of(self.joints)

    def joint_array(self, field: str) -> FloatArray:
        """A fresh (n_joints,) array of one numeric JointSpec field, in joint order."""
        if field not in ("neutral", "direction", "scale", "lower", "upper", "max_speed"):
            raise ValueError(f"not a numeric joint field: {field!r}")
        return np.array([float(getattr(j, field)) for j in self.joints])


def _hexapod_joints(leg: LegSpec) -> tuple[JointSpec, ...]:
    # Thigh yaw is measured counter-clockwise about the body's z axis, so on the right
    # side support (foot moving backward) is the falling direction: the paper flips
    # those signals (§5.1.2), here by direction = −1. Knee and ankle pitch are measured
    # per leg, positive lifting, so they share one direction.
    thigh_dir = 1.0 if leg.side == "left" else -1.0
    speed = 5.8  # LX-224HV: 0.18 s per 60° at 11.1 V (Table X prints "0.18 sec/rad")
    return (
        JointSpec(f"{leg.name}_thigh", leg.name, "thigh", 0.0, thigh_dir, 0.05, -0.8, 0.8, speed),
        JointSpec(f"{leg.name}_knee", leg.name, "knee", 0.0, 1.0, 1.0, -1.4, 1.4, speed),
        JointSpec(f"{leg.name}_ankle", leg.name, "ankle", 0.0, 1.0, 1.0, -1.4, 1.4, speed),
    )


def hexapod_layout() -> RobotLayout:
    """The paper's hexapod (§2.2, §6.2): six legs × thigh yaw, knee and ankle pitch.

    18 LX-224HV servos, whose range is 0–240° (±120° = ±2.09 rad about the centre); the
    limits used here (thigh ±0.8 rad, knee and ankle ±1.4 rad) keep the legs clear of
    each other and of the body. Neutral 0 rad is the servo centre, assembled with the
    coxa radial, femur horizontal and tibia vertical: the standing pose. Thigh scale
    0.05 rad per CPG unit turns Table XI's R = 5.5 into a ±0.275 rad (±16°) swing; knee
    and ankle amplitudes are given in radians (scale 1). Leg order FL, ML, RL, FR, MR,
    RR is Table XI's column order; joints are leg by leg (servo IDs 1–18).
    """
    legs = (
        LegSpec("FL", "left", "front"),
        LegSpec("ML", "left", "middle"),
        LegSpec("RL", "left", "rear"),
        LegSpec("FR", "right", "front"),
        LegSpec("MR", "right", "middle"),
        LegSpec("RR", "right", "rear"),
    )
    joints = tuple(j for leg in legs for j in _hexapod_joints(leg))
    return RobotLayout(legs, joints)


def quadruped_layout() -> RobotLayout:
    """The paper's full-elbow quadruped (§2.1, §6.1, Table VIII).

    Per leg: hip abduction (held at neutral), thigh pitch and knee pitch on MIT-protocol
    actuators. Angles follow §6.1: rotation toward the rear of the body is positive;
    thigh range −1.0…3.5 rad, knee −2.6…−0.6 rad, neutral 1.2 / −2.0 rad. The knee lifts
    the foot by turning negative (−2.0 → −2.25 rad in Fig. 25b), hence direction −1.
    Thigh scale 0.0952 rad per CPG unit is Table IX's R = 1.575 against the measured
    1.05…1.35 rad swing of Fig. 25a (0.15 / 1.575); knee amplitudes are in radians.
    """
    legs = (
        LegSpec("FL", "left", "front"),
        LegSpec("FR", "right", "front"),
        LegSpec("RL", "left", "rear"),
        LegSpec("RR", "right", "rear"),
    )
    speed = 8.0  # rad/s; the paper does not give one (Table VIII lists torque only)
    joints = tuple(
        j
        for leg in legs
        for j in (
            JointSpec(f"{leg.name}_hip", leg.name, "hip", 0.0, 1.0, 1.0, -0.5, 0.5, speed),
            JointSpec(f"{leg.name}_thigh", leg.name, "thigh", 1.2, 1.0, 0.0952, -1.0, 3.5, speed),
            JointSpec(f"{leg.name}_knee", leg.name, "knee", -2.0, -1.0, 1.0, -2.6, -0.6, speed),
        )
    )
    return RobotLayout(legs, joints)
