"""The plant behind the simulated devices: what the joints' motion does to the body.

:class:`Plant` is the interface the service's simulation talks to (a MuJoCo twin can
implement it later); :class:`KinematicPlant` is the implementation used now. It has no
dynamics: every tick it finds the stance feet (the lowest ones in the body frame), sets
body height, pitch and roll so that those feet rest on the terrain, and moves the body in
the plane by the rigid motion that keeps the stance feet fixed on the ground.

Conventions: x forward, y left, z up; roll, pitch, yaw are right-handed Z-Y-X Euler
angles, so pitch > 0 is nose down (the paper: on the down-slope "the pitch angle
increases", §5.2). Joint angles arrive in joint radians; the plant converts them back to
the controller's signal space, ``(q − neutral) · direction``, where by docs/design.md §3 a positive
thigh signal moves the foot backward (support) and a positive knee or ankle signal lifts it.

Not modelled: forces, slipping, falling, inertia, the hip abduction joint, feet that
leave the ground in flight phases (at least one foot always carries the body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from sim_stub.terrain import Flat, Terrain

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BodyState:
    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    forward_speed: float  # body-frame x velocity [m/s]
    support: tuple[bool, ...]  # per leg, in the plant's leg order


@dataclass(frozen=True)
class JointDrives:
    """What each joint's motor applies, over the joint vector: the MIT control law
    τ = kp·(position − q) + kd·(velocity − q̇) + torque (docs/ref/mit-can.md §1), in joint
    units [rad, rad/s, N·m/rad, N·m·s/rad, N·m]. A joint whose motor applies no torque has
    zeros in all five."""

    position: FloatArray
    velocity: FloatArray
    kp: FloatArray
    kd: FloatArray
    torque: FloatArray


class Plant(Protocol):
    """What the simulation needs from a body model, kinematic or physical."""

    def step(self, dt: float, joint_positions: FloatArray) -> BodyState:
        """Advance by ``dt`` [s] with the joints at ``joint_positions`` [rad]."""
        ...

    @property
    def state(self) -> BodyState: ...

    @property
    def fell(self) -> bool:
        """True once the body has fallen (latched); the rule is the plant's own."""
        ...


class MeasuredPlant(Plant, Protocol):
    """A plant that knows where its joints are, load included (the physics twin)."""

    @property
    def joint_positions(self) -> FloatArray: ...

    @property
    def joint_velocities(self) -> FloatArray: ...


class DrivenPlant(MeasuredPlant, Protocol):
    """A plant whose joints are the motors (the physics twin under MIT motors): it runs
    each motor's law on its joint, and the motors read their joints back."""

    def place(self, joint_positions: FloatArray) -> None:
        """Set the body down at rest in the pose ``joint_positions`` [rad], once."""
        ...

    def drive(self, dt: float, drives: JointDrives) -> BodyState:
        """Advance by ``dt`` [s] with the joints under ``drives``."""
        ...


@dataclass(frozen=True)
class LegGeometry:
    """One leg: where it is mounted and its joints (indices into the joint vector).

    ``kind`` "yaw" is the hexapod leg (thigh yaw about z, knee and ankle pitch; segments
    coxa, femur, tibia); "pitch" is the quadruped leg (thigh and knee pitch; segments
    thigh, shank; the hip abduction joint is held and ignored).
    """

    name: str
    kind: Literal["yaw", "pitch"]
    side: float  # +1 left, −1 right
    mount: tuple[float, float]  # x, y of the first joint on the body [m]
    mount_yaw: float  # direction the leg points out of the body [rad]
    segments: tuple[float, ...]  # [m]
    thigh: int
    knee: int
    ankle: int | None
    neutral: tuple[float, ...]  # joint neutral angles (thigh, knee[, ankle]) [rad]
    direction: tuple[float, ...]  # joint directions (thigh, knee[, ankle])


def _signal(leg: LegGeometry, q: FloatArray) -> tuple[float, float, float]:
    idx = (leg.thigh, leg.knee) + ((leg.ankle,) if leg.ankle is not None else ())
    s = [(q[i] - n) * d for i, n, d in zip(idx, leg.neutral, leg.direction, strict=True)]
    return s[0], s[1], (s[2] if len(s) > 2 else 0.0)


def foot_position(leg: LegGeometry, q: FloatArray) -> tuple[float, float, float]:
    """Foot position in the body frame [m] for joint angles ``q`` [rad]."""
    swing, lift, ankle = _signal(leg, q)
    if leg.kind == "yaw":
        coxa, femur, tibia = leg.segments
        femur_up = lift  # femur elevation above horizontal
        tibia_out = lift + ankle  # tibia tilt from vertical, outward
        reach = coxa + femur * math.cos(femur_up) + tibia * math.sin(tibia_out)
        z = femur * math.sin(femur_up) - tibia * math.cos(tibia_out)
        # The joint turns the leg counter-clockwise by q − neutral = side·swing (the right
        # side is mirrored by its direction), which moves the foot backward on both sides.
        heading = leg.mount_yaw + leg.side * swing
        return (
            leg.mount[0] + reach * math.cos(heading),
            leg.mount[1] + reach * math.sin(heading),
            z,
        )
    thigh_len, shank_len = leg.segments
    # Thigh angle from the downward vertical, positive swinging the foot backward;
    # the knee bends forward by 1.2 rad at neutral and more with a positive lift.
    hip_angle = 0.6 + swing
    bend = 1.2 + lift
    x = -thigh_len * math.sin(hip_angle) - shank_len * math.sin(hip_angle - bend)
    z = -thigh_len * math.cos(hip_angle) - shank_len * math.cos(hip_angle - bend)
    return leg.mount[0] + x, leg.mount[1], z


class KinematicPlant:
    """Body pose from stance feet on a terrain profile (see the module docstring)."""

    def __init__(
        self,
        legs: tuple[LegGeometry, ...],
        terrain: Terrain | None = None,
        contact_tolerance: float = 0.004,
    ) -> None:
        if len(legs) < 3:
            raise ValueError("a kinematic plant needs at least three legs")
        self._legs = legs
        self._terrain = terrain or Flat()
        self._tol = contact_tolerance
        self._x = self._y = self._yaw = 0.0
        self._z = self._roll = self._pitch = 0.0
        self._speed = 0.0
        self._last_feet: list[Foot] | None = None
        self._support = tuple(True for _ in legs)

    @property
    def state(self) -> BodyState:
        return BodyState(
            self._x,
            self._y,
            self._z,
            self._roll,
            self._pitch,
            self._yaw,
            self._speed,
            self._support,
        )

    @property
    def fell(self) -> bool:
        """Always False: the body rests on its lowest feet by construction, it cannot fall."""
        return False

    def step(self, dt: float, joint_positions: FloatArray) -> BodyState:
        feet = [foot_position(leg, joint_positions) for leg in self._legs]
        lowest = min(z for _, _, z in feet)
        stance = tuple(z <= lowest + self._tol for _, _, z in feet)
        self._move_in_plane(dt, feet, stance)
        self._rest_on_terrain(feet, stance)
        self._last_feet = feet
        self._support = stance
        return self.state

    # The two fits below are 3-unknown least squares over a handful of feet, solved from
    # their normal equations in plain floats: numpy's lstsq and matrix_rank took ~1 ms of
    # each plant step, holding the GIL that a dozen device threads in the world need.

    def _move_in_plane(self, dt: float, feet: list[Foot], stance: tuple[bool, ...]) -> None:
        """Rigid planar motion (vx, vy, ω) that keeps the stance feet still on the ground."""
        if self._last_feet is None or dt <= 0.0:
            return
        pairs = [
            (now, before)
            for now, before, down in zip(feet, self._last_feet, stance, strict=True)
            if down
        ]
        # A stance foot moving by d in the body frame means the body moved by −d:
        # d = −(v·dt + ω·dt × p), i.e. rows [1, 0, −py]·u = −dx and [0, 1, px]·u = −dy
        # for u = (vx, vy, ω)·dt.
        n = len(pairs)
        rx = -sum(p[0] - b[0] for p, b in pairs)
        ry = -sum(p[1] - b[1] for p, b in pairs)
        sx = sum(p[0] for p, _ in pairs)
        sy = sum(p[1] for p, _ in pairs)
        srr = sum(p[0] * p[0] + p[1] * p[1] for p, _ in pairs)
        rw = sum(p[1] * (p[0] - b[0]) - p[0] * (p[1] - b[1]) for p, b in pairs)
        solution = _solve3(((n, 0.0, -sy), (0.0, n, sx), (-sy, sx, srr)), (rx, ry, rw))
        # One stance foot (or all at one point) fixes no turn: the mean translation.
        vx_dt, vy_dt, w_dt = (rx / n, ry / n, 0.0) if solution is None else solution
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        self._x += c * vx_dt - s * vy_dt
        self._y += s * vx_dt + c * vy_dt
        self._yaw = math.remainder(self._yaw + w_dt, math.tau)
        self._speed = vx_dt / dt

    def _rest_on_terrain(self, feet: list[Foot], stance: tuple[bool, ...]) -> None:
        """Body z, pitch, roll putting the stance feet on the ground (small-angle fit)."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        down = [f for f, d in zip(feet, stance, strict=True) if d]
        # world z of a body point ≈ z + pz − tan(pitch)·px + tan(roll)·py (pitch > 0: nose
        # down); fitting tangents makes a uniform slope come out at its exact angle.
        rows = [(1.0, -px, py) for px, py, _ in down]
        b = [self._terrain.height(self._x + c * px - s * py) - pz for px, py, pz in down]
        s1, sx, sy = (sum(r[i] for r in rows) for i in range(3))
        sxx = sum(r[1] * r[1] for r in rows)
        sxy = sum(r[1] * r[2] for r in rows)
        syy = sum(r[2] * r[2] for r in rows)
        rhs = (sum(b), sum(r[1] * v for r, v in zip(rows, b, strict=True)),
               sum(r[2] * v for r, v in zip(rows, b, strict=True)))
        solution = _solve3(((s1, sx, sy), (sx, sxx, sxy), (sy, sxy, syy)), rhs)
        if solution is not None:
            z, tan_pitch, tan_roll = solution
            pitch, roll = math.atan(tan_pitch), math.atan(tan_roll)
        else:
            # Two feet (trot, gallop) or one, or feet in a line: keep the angles the line
            # does not fix.
            pitch, roll = self._pitch, self._roll
            z = sum(v + px * math.tan(pitch) - py * math.tan(roll)
                    for v, (px, py, _) in zip(b, down, strict=True)) / len(down)
        self._z, self._pitch, self._roll = float(z), float(pitch), float(roll)


Foot = tuple[float, float, float]
_SINGULAR = 1e-12  # |det| of a normal matrix below this (relative to its scale): no solution


def _solve3(
    m: tuple[tuple[float, float, float], ...], v: tuple[float, float, float]
) -> tuple[float, float, float] | None:
    """x with m·x = v for a symmetric 3×3 ``m`` (Cramer's rule), None if ``m`` is singular."""
    (a, b, c), (_, e, f), (_, _, i) = m
    cof0, cof1, cof2 = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * cof0 + b * cof1 + c * cof2
    scale = max(abs(a), abs(e), abs(i)) ** 3
    if scale == 0.0 or abs(det) <= _SINGULAR * scale:
        return None
    x, y, z = v
    return (
        (cof0 * x + cof1 * y + cof2 * z) / det,
        (cof1 * x + (a * i - c * c) * y + (b * c - a * f) * z) / det,
        (cof2 * x + (b * c - a * f) * y + (a * e - b * b) * z) / det,
    )
