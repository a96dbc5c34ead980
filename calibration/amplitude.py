"""Joint amplitudes from leg geometry (§3.5, Fig. 7, Eq. 7–10; Bai [50]).

Thigh (Eq. 8; Eq. 7 is β = 1/2): in support, which lasts the fraction β of a cycle, the
body advances β·S for a stride S [m] per cycle, and the stance foot sweeps a chord
2·L·sin A_h about the thigh axis, L being the foot's lever arm about that axis:

    A_h = arcsin(β·S / (2·L)),   L = l₁·cos θ₁ + l₂·cos θ₂            (Eq. 8)

For the quadruped's pitch thigh L is the foot's depth below the hip (θ from the
vertical). The hexapod's thigh turns about the vertical, so there L is the foot's
horizontal reach (Σ l·sin θ); the chord argument is the same.

Knee (Eq. 9, 10): at mid-swing the thigh is centred and the knee at its amplitude A_k,
lifting the foot by

    H = l₂·cos θ₂ − l₂·cos(θ₂ + A_k)                                 (Eq. 9)
    A_k = arccos((l₂·cos θ₂ − H) / l₂) − θ₂                           (Eq. 10)

For the hexapod the knee turns femur and tibia together and the ankle turns the tibia
further by k₁·A_k (Eq. 6), so Eq. 9 becomes a sum over the segments the knee moves,
H = Σ l·(cos θ − cos(θ + g·A_k)) with g = 1 for the femur and 1 + k₁ for the tibia;
it is monotone in A_k and inverted by bisection (which reproduces Eq. 10 for one
segment). Angles θ here are the segments' angles from the downward vertical at the
neutral pose, measured positive in the direction the knee lifts; the values come from
:mod:`sim_stub.geometry` and the conventions of :func:`sim_stub.plant.foot_position`.

Lengths in metres, angles in radians. CPG units are joint radians divided by the joint's
``scale`` (docs/design.md §3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from sim_stub import geometry

Kind = Literal["hexapod", "quadruped"]
_BISECTIONS = 60


@dataclass(frozen=True)
class Segment:
    """One link below the thigh axis: length [m], angle from the downward vertical at the
    neutral pose [rad], and how many radians it turns per radian of knee (0: not at all)."""

    length: float
    angle: float
    knee_gain: float


@dataclass(frozen=True)
class LegModel:
    """Fig. 7 for one robot: the segments below the thigh axis and the thigh's axis."""

    kind: Kind
    thigh_axis: Literal["pitch", "yaw"]
    segments: tuple[Segment, ...]
    ankle_ratio: float = 0.0  # k₁ = A_a / A_k of Eq. 6

    @property
    def lever_arm(self) -> float:
        """L of Eq. 8 [m]: depth below a pitch axis, reach from a yaw axis."""
        if self.thigh_axis == "pitch":
            return sum(s.length * math.cos(s.angle) for s in self.segments)
        return sum(s.length * math.sin(s.angle) for s in self.segments)

    def clearance(self, knee: float) -> float:
        """Foot lift H [m] at mid-swing for knee amplitude ``knee`` [rad] (Eq. 9)."""
        return sum(s.length * (math.cos(s.angle) - math.cos(s.angle + s.knee_gain * knee))
                   for s in self.segments if s.knee_gain)

    @property
    def max_knee(self) -> float:
        """Largest knee amplitude [rad] over which :meth:`clearance` rises monotonically."""
        return min((math.pi - s.angle) / s.knee_gain for s in self.segments if s.knee_gain)


def leg_model(kind: Kind, ankle_ratio: float = 0.0, body: geometry.Body | None = None
              ) -> LegModel:
    """The described leg (``body``, default the shipped robot's) as Eq. 7–10 see it.

    ``ankle_ratio`` is k₁ = A_a / A_k of Eq. 6 (hexapod only; the quadruped has no ankle).
    Quadruped: thigh and shank (0.35 m each shipped); at neutral (1.2 / −2.0 rad) the
    thigh leans 0.6 rad from the vertical and the shank 0.6 rad the other way, which
    bending the knee increases. Hexapod: coxa and femur horizontal, tibia vertical at
    neutral.
    """
    if not (math.isfinite(ankle_ratio) and ankle_ratio >= 0.0):
        raise ValueError(f"ankle_ratio must be a finite number ≥ 0, got {ankle_ratio!r}")
    if kind == "quadruped":
        if ankle_ratio:
            raise ValueError("the quadruped has no ankle: ankle_ratio must be 0")
        thigh, shank = (body or geometry.QUADRUPED_BODY).segments
        return LegModel(kind, "pitch", (Segment(thigh, 0.6, 0.0), Segment(shank, 0.6, 1.0)))
    if kind == "hexapod":
        coxa, femur, tibia = (body or geometry.HEXAPOD_BODY).segments
        half_pi = 0.5 * math.pi
        return LegModel(kind, "yaw", (Segment(coxa, half_pi, 0.0), Segment(femur, half_pi, 1.0),
                                      Segment(tibia, 0.0, 1.0 + ankle_ratio)), ankle_ratio)
    raise ValueError(f"unknown robot kind {kind!r}; known: hexapod, quadruped")


def _positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def thigh_amplitude(step_length: float, duty: float, lever_arm: float) -> float:
    """Eq. 8: A_h [rad] for stride ``step_length`` S [m] per cycle, duty factor β ∈ (0, 1)
    and lever arm L [m]. ValueError if β·S exceeds the 2·L chord the leg can sweep."""
    _positive("step_length", step_length)
    _positive("lever_arm", lever_arm)
    if not (isinstance(duty, int | float) and 0.0 < duty < 1.0):
        raise ValueError(f"duty must be in (0, 1), got {duty!r}")
    ratio = duty * step_length / (2.0 * lever_arm)
    if ratio > 1.0:
        raise ValueError(f"a stride of {step_length} m at duty {duty} needs a stance chord "
                         f"of {duty * step_length:.3f} m; the leg sweeps at most "
                         f"{2 * lever_arm:.3f} m")
    return math.asin(ratio)


def stride(thigh: float, duty: float, lever_arm: float) -> float:
    """Eq. 8 solved for S [m]: the stride a thigh amplitude A_h [rad] gives."""
    _positive("lever_arm", lever_arm)
    if not (isinstance(duty, int | float) and 0.0 < duty < 1.0):
        raise ValueError(f"duty must be in (0, 1), got {duty!r}")
    if not (math.isfinite(thigh) and 0.0 <= thigh <= 0.5 * math.pi):
        raise ValueError(f"thigh amplitude must be in [0, π/2] rad, got {thigh!r}")
    return 2.0 * lever_arm * math.sin(thigh) / duty


def knee_amplitude_two_link(clearance: float, shank: float, angle: float) -> float:
    """Eq. 10: A_k [rad] lifting the foot by ``clearance`` H [m] with a shank of length l₂
    [m] at ``angle`` θ₂ [rad] from the vertical."""
    _positive("clearance", clearance)
    _positive("shank", shank)
    cos_new = (shank * math.cos(angle) - clearance) / shank
    if cos_new < -1.0:
        raise ValueError(f"a {shank} m shank at θ₂ = {angle} rad lifts the foot at most "
                         f"{shank * (math.cos(angle) + 1.0):.3f} m, asked for {clearance} m")
    return math.acos(cos_new) - angle


def knee_amplitude(model: LegModel, clearance: float) -> float:
    """A_k [rad] lifting the foot by ``clearance`` H [m] (Eq. 9 inverted, module docstring)."""
    _positive("clearance", clearance)
    lo, hi = 0.0, model.max_knee
    if model.clearance(hi) < clearance:
        raise ValueError(f"the {model.kind} leg lifts its foot at most "
                         f"{model.clearance(hi):.3f} m, asked for {clearance} m")
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if model.clearance(mid) < clearance else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Design:
    """Amplitudes for a stride and a foot clearance, in joint radians and CPG units."""

    step_length: float  # S [m per cycle]
    clearance: float  # H [m]
    duty: float  # β
    thigh: float  # A_h [rad]
    knee: float  # A_k [rad]
    ankle: float  # A_a = k₁·A_k [rad]
    thigh_cpg: float  # R = A_h / thigh scale [CPG units]
    knee_cpg: float  # A_k / knee scale
    ankle_cpg: float  # A_a / ankle scale


def design(model: LegModel, step_length: float, clearance: float, duty: float, *,
           scales: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> Design:
    """Eq. 8 and Eq. 10 for ``model``: amplitudes for stride S [m], clearance H [m] and
    duty β; the ankle follows the knee by the model's k₁ (Eq. 6); ``scales`` are the
    thigh, knee and ankle joints' rad per CPG unit."""
    for name, value in zip(("thigh scale", "knee scale", "ankle scale"), scales, strict=True):
        _positive(name, value)
    a_h = thigh_amplitude(step_length, duty, model.lever_arm)
    a_k = knee_amplitude(model, clearance)
    a_a = model.ankle_ratio * a_k
    return Design(step_length, clearance, duty, a_h, a_k, a_a,
                  a_h / scales[0], a_k / scales[1], a_a / scales[2])
