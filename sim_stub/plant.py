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
        self._last_feet: FloatArray | None = None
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
        feet = np.array([foot_position(leg, joint_positions) for leg in self._legs])
        lowest = feet[:, 2].min()
        stance = feet[:, 2] <= lowest + self._tol
        self._move_in_plane(dt, feet, stance)
        self._rest_on_terrain(feet, stance)
        self._last_feet = feet
        self._support = tuple(bool(s) for s in stance)
        return self.state

    def _move_in_plane(self, dt: float, feet: FloatArray, stance: FloatArray) -> None:
        """Rigid planar motion (vx, vy, ω) that keeps the stance feet still on the ground."""
        if self._last_feet is None or dt <= 0.0:
            return
        moved = feet[stance, :2] - self._last_feet[stance, :2]
        where = feet[stance, :2]
        # A stance foot moving by d in the body frame means the body moved by −d:
        # d = −(v·dt + ω·dt × p). Least squares for (vx, vy, ω)·dt.
        rows = []
        rhs = []
        for (px, py), (dx, dy) in zip(where, moved, strict=True):
            rows += [[1.0, 0.0, -py], [0.0, 1.0, px]]
            rhs += [-dx, -dy]
        if len(rows) < 4:
            (vx_dt, vy_dt), w_dt = -moved.mean(axis=0), 0.0
        else:
            sol, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
            vx_dt, vy_dt, w_dt = (float(v) for v in sol)
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        self._x += c * vx_dt - s * vy_dt
        self._y += s * vx_dt + c * vy_dt
        self._yaw = math.remainder(self._yaw + w_dt, math.tau)
        self._speed = vx_dt / dt

    def _rest_on_terrain(self, feet: FloatArray, stance: FloatArray) -> None:
        """Body z, pitch, roll putting the stance feet on the ground (small-angle fit)."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        ground = np.array(
            [self._terrain.height(self._x + c * fx - s * fy) for fx, fy, _ in feet[stance]]
        )
        px, py, pz = feet[stance].T
        # world z of a body point ≈ z + pz − tan(pitch)·px + tan(roll)·py (pitch > 0: nose
        # down); fitting tangents makes a uniform slope come out at its exact angle.
        a = np.column_stack([np.ones_like(px), -px, py])
        b = ground - pz
        if np.linalg.matrix_rank(a) == 3:
            z, tan_pitch, tan_roll = np.linalg.lstsq(a, b, rcond=None)[0]
            pitch, roll = math.atan(tan_pitch), math.atan(tan_roll)
        else:
            # Two feet (trot, gallop) or one: keep the angles the line does not fix.
            pitch, roll = self._pitch, self._roll
            z = float(np.mean(b + px * math.tan(pitch) - py * math.tan(roll)))
        self._z, self._pitch, self._roll = float(z), float(pitch), float(roll)
