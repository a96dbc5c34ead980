"""Gait presets from every parameter table of the paper (§5, §6).

Presets keep the paper's numbers in the paper's units: ω in rad per control step, a and μ
in 1 per step, with ``step_length`` (0.05 s; docs/design.md §3) converting them to seconds. R is
in CPG units, scaled to joint radians by each joint's ``scale`` (:mod:`controllers.layout`);
knee and ankle amplitudes A_k, A_a of Eq. 5–6 are given for joints of scale 1, i.e. in
radians. Phase offsets are lags per leg name (docs/design.md §3): quadruped table columns φ1…φ4
are FL, RR, FR, RL and hexapod columns φ1…φ6 are FL, ML, RL, FR, MR, RR, the only reading
under which every table reproduces the footfall sequences of the text.

Values the paper does not give are chosen here and marked "chosen": μ (the tables omit
it), the knee/ankle amplitudes of the simulation tables (Fig. 25b gives the quadruped's
≈ 0.25 rad knee lift), the pattern filter rate, the quadruped's k_y (Table IV's are for
another form of the yaw term, see ``_WALK_GAINS``), and the hexapod feedback gains (the paper
builds feedback for the quadruped only, §7; zero here, the description may set them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controllers.duty import bi_gd_cpg
from controllers.feedback import FeedbackGains
from controllers.layout import RobotLayout

PI = math.pi

# chosen: μ = 0.5 /step (10 /s) re-locks a six-leg chain in under 2 s; the gait-pattern
# filter (ω, Θ̃, β) at 0.5 /step (10 /s) keeps every joint below its servo's speed while
# gaits change.
MU = 0.5
PATTERN_RATE = 0.5
STEP_LENGTH = 0.05  # s per paper control step (docs/design.md §3)


@dataclass(frozen=True)
class GaitPreset:
    """One gait: network targets, mapping amplitudes and feedback gains (module docstring)."""

    name: str
    source: str  # the paper's table(s) the numbers come from
    phase_offsets: tuple[tuple[str, float], ...]  # (leg, lag [rad]) for every leg
    duty: float  # β, support fraction of the cycle (Eq. 4)
    omega: float  # network frequency [rad/step]
    thigh: float  # R [CPG units]
    knee: float  # A_k [knee CPG units]
    ankle: float  # A_a [ankle CPG units]
    offset: float = 0.0  # C [CPG units]
    mu: float = MU  # [1/step]
    a: float = 2.0  # [1/step]
    gains: FeedbackGains = field(default_factory=lambda: FeedbackGains(0.0, 0.0, 0.0))
    step_length: float = STEP_LENGTH  # [s]
    pattern_rate: float = PATTERN_RATE  # [1/step]

    def __post_init__(self) -> None:
        owner = f"GaitPreset {self.name!r}"
        for name in ("duty", "omega", "thigh", "knee", "ankle", "offset", "mu", "a",
                     "step_length", "pattern_rate"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{owner}: {name} must be a finite number, got {value!r}")
        if not 0.0 < self.duty < 1.0:
            raise ValueError(f"{owner}: duty must be in (0, 1), got {self.duty}")
        for name in ("omega", "thigh", "knee", "ankle"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{owner}: {name} must be ≥ 0, got {getattr(self, name)}")
        for name in ("mu", "a", "step_length", "pattern_rate"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{owner}: {name} must be > 0, got {getattr(self, name)}")
        legs = [leg for leg, _ in self.phase_offsets]
        if not legs or len(set(legs)) != len(legs):
            raise ValueError(f"{owner}: phase_offsets must name each leg once, got {legs}")
        if not all(math.isfinite(lag) for _, lag in self.phase_offsets):
            raise ValueError(f"{owner}: phase_offsets must be finite")

    @property
    def legs(self) -> tuple[str, ...]:
        return tuple(leg for leg, _ in self.phase_offsets)

    def lag(self, leg: str) -> float:
        """Phase lag of ``leg`` [rad]."""
        for name, value in self.phase_offsets:
            if name == leg:
                return value
        raise ValueError(f"gait {self.name!r} has no leg {leg!r}; legs: {self.legs}")

    @property
    def omega_per_second(self) -> float:
        """Network frequency [rad/s]."""
        return self.omega / self.step_length

    @property
    def frequency_hz(self) -> float:
        return self.omega_per_second / (2.0 * PI)


def _quad(phi: tuple[float, float, float, float]) -> tuple[tuple[str, float], ...]:
    """Table columns φ1…φ4 are FL, RR, FR, RL (docs/design.md §3)."""
    return tuple(zip(("FL", "RR", "FR", "RL"), phi, strict=True))


def _hex(phi: tuple[float, ...]) -> tuple[tuple[str, float], ...]:
    """Table XI columns φ1…φ6 are FL, ML, RL, FR, MR, RR."""
    return tuple(zip(("FL", "ML", "RL", "FR", "MR", "RR"), phi, strict=True))


_WALK = _quad((0.0, PI / 2, PI, 3 * PI / 2))  # FL–RR–FR–RL
_TROT = _quad((0.0, 0.0, PI, PI))  # (FL, RR)–(FR, RL); the extracted "Õ" is 0, "π̃" is π
_GALLOP = _quad((0.0, PI, 0.0, PI))  # (FL, FR)–(RL, RR); Table VI's "π²" is π
# chosen by Eq. 10 (§3.5) for the simulations: a swing clearance H = 0.02 m on the shipped
# leg (l₂ = 0.35 m, θ₂ = 0.6 rad) needs A_k = 0.0948 rad. In the twin a higher clearance
# rolls the two-leg-support walk and trot further (H = 0.058 m, the old A_k = 0.25: walk
# roll ±0.22 rad, 0.04 m/s; docs/twin.md). The slope presets lift H = 0.03 m
# (A_k = 0.1383 rad): on the 11° ramp the ground rises under the swinging foot; with the
# trot's stride-form k_y 16 the RG trot-slope crosses in 29.8 s at 0.02 m and in 16.9 s
# at 0.03 m (with Table V's k_y 0.12 it stalled on the up-ramp at 0.02 m and fell at
# 0.03–0.04 m; docs/twin.md). The physical robot's presets (Table IX) keep the knee swing
# it measured, −2.0 → −2.25 rad (Fig. 25b / 27b).
_KNEE_Q = 0.0948
_KNEE_SLOPE = 0.1383
_KNEE_ROBOT = 0.25
# k_p, k_r are Table IV's. Its k_y (0.16, 0.12, 0.28) are gains of an additive thigh offset,
# which in the twin does not steer (controllers.feedback); here k_y is the stride form's
# [stride fraction per rad], chosen from `gaitd bench heading --robot quadruped --ky
# 0,0.16,2,4,8,16,32` on the twin of 2026-12-16: trot reaches a 0.5 rad heading step
# within 0.1 rad in 5.1 s at k_y = 16; walk is slowest (12.9 s at k_y = 32: skid-steering
# a 0.9 × 0.4 m footprint on rigid hips); that gallop barely advances (0.02 m/s) and every
# k_y > 0 turned it away from the heading, so it has none until the twin walks it.
_WALK_GAINS = FeedbackGains(0.62, 0.31, 32.0)  # Table IV; k_y chosen
_TROT_GAINS = FeedbackGains(0.81, 0.45, 16.0)  # Table IV (= Table V); k_y chosen
_GALLOP_GAINS = FeedbackGains(0.93, 0.39, 0.0)  # Table IV (= Table V, VII); k_y chosen


def _q(name: str, source: str, lags: tuple[tuple[str, float], ...], omega: float,  # noqa: PLR0917
       thigh: float, gains: FeedbackGains, a: float = 2.0, knee: float = _KNEE_Q) -> GaitPreset:
    return GaitPreset(name, source, lags, 0.5, omega, thigh, knee, 0.0, a=a, gains=gains)


# Garbled ω cells: a fraction printed as "(20/π)/22.5" or "(π/20)/20" is read as π/22.5
# and π/20 (the numerator is the π of π/x, the denominator x); "(20/π)/225" in Table VI is
# π/22.5 with the decimal point lost, as Table VII's same gallop shows.
QUADRUPED_GAITS: dict[str, GaitPreset] = {
    p.name: p
    for p in (
        _q("walk", "Table I; gains Table IV", _WALK, PI / 20, 1.05, _WALK_GAINS),
        _q("trot", "Table I; gains Table IV", _TROT, PI / 22.5, 2.55, _TROT_GAINS),
        _q("gallop", "Table I; gains Table IV", _GALLOP, PI / 20, 1.35, _GALLOP_GAINS),
        _q("trot-slope", "Table V", _TROT, PI / 17.5, 2.78, _TROT_GAINS, a=2.4, knee=_KNEE_SLOPE),
        _q("gallop-slope", "Table V", _GALLOP, PI / 16, 1.56, _GALLOP_GAINS, a=2.4,
           knee=_KNEE_SLOPE),
        _q("walk-gd", "Table VI (GD-CPG, no feedback)", _WALK, PI / 20, 1.05,
           FeedbackGains(0.0, 0.0, 0.0)),
        _q("gallop-gd", "Table VI (GD-CPG, no feedback)", _GALLOP, PI / 22.5, 1.35,
           FeedbackGains(0.0, 0.0, 0.0)),
        _q("walk-rg", "Table VII (RG-CPG)", _WALK, PI / 20, 1.05, _WALK_GAINS),
        _q("gallop-rg", "Table VII (RG-CPG)", _GALLOP, PI / 22.5, 1.35, _GALLOP_GAINS),
        # Table IX: the physical robot, GD-CPG without feedback; "(2π/π)/18.5" is π/18.5.
        _q("walk-robot", "Table IX", _WALK, PI / 20, 1.575, FeedbackGains(0.0, 0.0, 0.0),
           knee=_KNEE_ROBOT),
        _q("trot-robot", "Table IX", _TROT, PI / 18.5, 1.426, FeedbackGains(0.0, 0.0, 0.0),
           knee=_KNEE_ROBOT),
    )
}

# Table XI. Tetrapod lags print as "0, 2π/2, 4π/2, 4π/2, 0, 2π/2": read as thirds, the
# only reading that gives the text's (FL, MR)–(ML, RR)–(RL, FR) and matches the wave
# gait's steps of π/3 and the tetrapod's three groups. Tetrapod and wave use the BI-GD-CPG
# fit with ω_p = π/10 (swing) and ω_q = π/20 / π/50 (support): β = 2/3 and 5/6 (§3.3).
_TETRAPOD_OMEGA, _TETRAPOD_DUTY = bi_gd_cpg(PI / 10, PI / 20)
_WAVE_OMEGA, _WAVE_DUTY = bi_gd_cpg(PI / 10, PI / 50)
_KNEE_H, _ANKLE_H = 0.25, 0.125  # chosen: ≈ 14° knee lift, ankle half of it (Eq. 6)

HEXAPOD_GAITS: dict[str, GaitPreset] = {
    p.name: p
    for p in (
        GaitPreset("tripod", "Table XI", _hex((0.0, PI, 0.0, PI, 0.0, PI)), 0.5, PI / 10,
                   5.5, _KNEE_H, _ANKLE_H),
        GaitPreset("tetrapod", "Table XI (BI-GD-CPG)",
                   _hex((0.0, 2 * PI / 3, 4 * PI / 3, 4 * PI / 3, 0.0, 2 * PI / 3)),
                   _TETRAPOD_DUTY, _TETRAPOD_OMEGA, 5.5, _KNEE_H, _ANKLE_H),
        GaitPreset("wave", "Table XI (BI-GD-CPG)",
                   _hex((0.0, PI / 3, 2 * PI / 3, PI, 4 * PI / 3, 5 * PI / 3)),
                   _WAVE_DUTY, _WAVE_OMEGA, 5.5, _KNEE_H, _ANKLE_H),
    )
}


def gaits_for(layout: RobotLayout) -> dict[str, GaitPreset]:
    """The preset family whose legs are exactly the layout's legs (a fresh dict)."""
    legs = set(layout.leg_names)
    for family in (QUADRUPED_GAITS, HEXAPOD_GAITS):
        if set(next(iter(family.values())).legs) == legs:
            return dict(family)
    raise ValueError(f"no shipped gait presets for legs {sorted(legs)}; the quadruped presets "
                     f"use FL, FR, RL, RR and the hexapod presets FL, ML, RL, FR, MR, RR")
