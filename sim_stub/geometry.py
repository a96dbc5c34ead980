"""The robot's body as its description gives it, and the leg geometry built from it.

:class:`Body` is what the ``[geometry]``, ``[trunk]`` and ``[actuator]`` tables of a robot
description say (docs/design.md §5): leg segment lengths, where the hips sit, the foot radius, the
trunk's size, the whole robot's mass and the actuator model. The kinematic plant, the
MuJoCo twin and the amplitude design (Eq. 7–10) are all built from it, so they and the
service always describe the same robot. :data:`HEXAPOD_BODY` and :data:`QUADRUPED_BODY`
are the shipped descriptions' bodies (a test pins them to the TOML files), used where a
robot is named rather than described (``gaitd tune --robot``, ``gaitd bench paper``).

Joint axes follow from the kind: the hexapod's thigh turns about the vertical and its knee
and ankle pitch (§2.2, Fig. 2); the quadruped's thigh and knee pitch about the body's y
axis and its hip abduction is held (§2.1). Physical parameters the paper does not give
(link masses, inertias, friction, contact softness, rotor inertia) are in
:mod:`sim_stub.twin.robots` and docs/twin.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from controllers.layout import Position, Side
from sim_stub.plant import LegGeometry

_HEXAPOD_VERTEX = {"front": 30.0, "middle": 90.0, "rear": 150.0}  # degrees, left side


@dataclass(frozen=True)
class Servo:
    """A hobby position servo as a DC motor with a position loop: the nominal point
    (``voltage`` [V], ``stall_torque`` [N·m], ``no_load_speed`` [rad/s]) and the servo's
    own loop gains ``kp`` [N·m/rad] and ``kd`` [N·m·s/rad] (voltage clamped at the supply)."""

    voltage: float
    stall_torque: float
    no_load_speed: float
    kp: float
    kd: float


@dataclass(frozen=True)
class PdJoint:
    """One MIT-protocol joint: τ = kp·(q* − q) + kd·(q̇* − q̇), clamped at ±``torque_limit``
    (the named motor model's torque range) [N·m/rad, N·m·s/rad, N·m]."""

    kp: float
    kd: float
    torque_limit: float


@dataclass(frozen=True)
class Body:
    """A robot's body (module docstring). Lengths in metres, mass in kilograms.

    ``segments``: hexapod coxa, femur, tibia; quadruped thigh, shank. ``hip``: hexapod
    (radius of the hip circle, 0); quadruped (x, y) of the front-left hip from the trunk
    centre, the others mirrored. ``trunk``: full size along x, y, z (the hexapod's plate:
    the circumscribed diameter twice, thickness). ``mass``: the whole robot.
    """

    segments: tuple[float, ...]
    hip: tuple[float, float]
    foot_radius: float
    trunk: tuple[float, float, float]
    mass: float

    def __post_init__(self) -> None:
        values = (*self.segments, *self.hip, self.foot_radius, *self.trunk, self.mass)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise ValueError(f"Body: every dimension must be a finite number, got {self}")
        if min(self.segments) <= 0.0 or self.foot_radius <= 0.0 or min(self.trunk) <= 0.0 \
                or self.mass <= 0.0:
            raise ValueError(f"Body: segments, foot radius, trunk size and mass must be > 0, "
                             f"got {self}")


# The shipped descriptions' bodies (firmware_host/robots/*.toml; tests pin them equal).
HEXAPOD_BODY = Body(segments=(0.045, 0.075, 0.13), hip=(0.12, 0.0), foot_radius=0.01,
                    trunk=(0.25, 0.25, 0.04), mass=2.37)
QUADRUPED_BODY = Body(segments=(0.35, 0.35), hip=(0.45, 0.20), foot_radius=0.03,
                      trunk=(1.0, 0.3, 0.12), mass=50.0)
HEXAPOD_SERVO = Servo(voltage=11.1, stall_torque=1.96, no_load_speed=5.8, kp=20.0, kd=0.05)
QUADRUPED_PD = PdJoint(kp=2000.0, kd=35.0, torque_limit=210.0)
SHIPPED_BODIES = {"hexapod": HEXAPOD_BODY, "quadruped": QUADRUPED_BODY}


@dataclass(frozen=True)
class LegJoints:
    """Which joints (indices into the joint vector) drive one leg, and their scaling."""

    name: str
    side: Side
    position: Position
    thigh: int
    knee: int
    ankle: int | None
    neutral: tuple[float, ...]  # thigh, knee[, ankle] [rad]
    direction: tuple[float, ...]  # thigh, knee[, ankle]


def build_legs(
    kind: Literal["hexapod", "quadruped"], legs: Sequence[LegJoints], body: Body | None = None
) -> tuple[LegGeometry, ...]:
    """Leg geometries for ``kind`` with the joints of ``legs`` on ``body`` (default: the
    shipped robot of that kind)."""
    body = body or SHIPPED_BODIES[kind]
    out = []
    for leg in legs:
        side = 1.0 if leg.side == "left" else -1.0
        if kind == "hexapod":
            if leg.ankle is None:
                raise ValueError(f"hexapod leg {leg.name!r} needs an ankle joint")
            if len(body.segments) != 3:
                raise ValueError("a hexapod leg has three segments (coxa, femur, tibia), "
                                 f"got {body.segments}")
            angle = math.radians(_HEXAPOD_VERTEX[leg.position]) * side
            radius = body.hip[0]
            mount = (radius * math.cos(angle), radius * math.sin(angle))
            out.append(LegGeometry(leg.name, "yaw", side, mount, angle, body.segments,
                                   leg.thigh, leg.knee, leg.ankle, leg.neutral, leg.direction))
        else:
            if leg.position == "middle":
                raise ValueError(f"quadruped leg {leg.name!r} cannot be in the middle")
            if len(body.segments) != 2:
                raise ValueError("a quadruped leg has two segments (thigh, shank), "
                                 f"got {body.segments}")
            x = body.hip[0] * (1.0 if leg.position == "front" else -1.0)
            mount = (x, body.hip[1] * side)
            out.append(LegGeometry(leg.name, "pitch", side, mount, side * math.pi / 2,
                                   body.segments, leg.thigh, leg.knee, None, leg.neutral[:2],
                                   leg.direction[:2]))
    return tuple(out)
