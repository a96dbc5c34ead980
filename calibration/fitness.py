"""The motion fitness of §4.2.2 (Eq. 18–21) on a batch of episodes.

    Fitness = V̄ · ∇_P · ∇_R · ∇_Y                                        (Eq. 18)
    ∇_A     = (1 / (1 + (1/τ)·Σ_t |θ_A(t)|))^β_A,   A ∈ {P, R, Y}        (Eq. 19–21)

V̄ is the mean forward speed [m/s] along the start heading, θ_P, θ_R, θ_Y the body
pitch, roll and yaw [rad] (yaw against the start heading), τ the episode length [s].
The sum over simulation steps divided by τ is read as the time average of |θ|, taken
here with the trapezoidal rule over the episode's sample times. β_P = β_R = β_Y = 1 as
the paper sets them; a larger β weighs that angle more against speed.

A fall is a failed episode: its fitness is −inf, below any episode that stayed up,
however slow or backward (DE's selection, Eq. 17, never keeps it over one that did).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

FALL = -math.inf


class Episodes(Protocol):
    """What the fitness reads from :class:`calibration.episode.EpisodeResult`."""

    @property
    def times(self) -> FloatArray: ...  # (T,) s
    @property
    def pitch(self) -> FloatArray: ...  # (B, T) rad
    @property
    def roll(self) -> FloatArray: ...  # (B, T) rad
    @property
    def yaw(self) -> FloatArray: ...  # (B, T) rad
    @property
    def forward_speed(self) -> FloatArray: ...  # (B,) m/s
    @property
    def fell(self) -> npt.NDArray[np.bool_]: ...  # (B,)


@dataclass(frozen=True)
class Exponents:
    """β_P, β_R, β_Y of Eq. 19–21 (≥ 0; the paper uses 1, 1, 1)."""

    pitch: float = 1.0
    roll: float = 1.0
    yaw: float = 1.0

    def __post_init__(self) -> None:
        for name in ("pitch", "roll", "yaw"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"Exponents: β_{name} must be a finite number ≥ 0, "
                                 f"got {value!r}")


@dataclass(frozen=True)
class FitnessTerms:
    """Eq. 18–21 per episode, (B,) each: the fitness and its four factors."""

    fitness: FloatArray
    speed: FloatArray  # V̄ [m/s]
    pitch: FloatArray  # ∇_P
    roll: FloatArray  # ∇_R
    yaw: FloatArray  # ∇_Y


def mean_abs(times: FloatArray, angle: FloatArray) -> FloatArray:
    """(1/τ)·∫|θ| dt over the episode [rad], per row of ``angle`` (B, T)."""
    duration = float(times[-1] - times[0])
    integral: FloatArray = np.trapezoid(np.abs(angle), times, axis=-1)
    return integral / duration


def _check(episodes: Episodes) -> tuple[FloatArray, int]:
    times = np.asarray(episodes.times, dtype=float)
    if times.ndim != 1 or times.size < 2 or not np.all(np.diff(times) > 0.0):
        raise ValueError("episode times must be a strictly increasing (T,) array, T ≥ 2")
    batch = np.shape(episodes.forward_speed)
    if len(batch) != 1:
        raise ValueError(f"forward_speed must be (B,), got shape {batch}")
    for name in ("pitch", "roll", "yaw"):
        shape = np.shape(getattr(episodes, name))
        if shape != (batch[0], times.size):
            raise ValueError(f"{name} must be (B, T) = ({batch[0]}, {times.size}), got {shape}")
    if np.shape(episodes.fell) != batch:
        raise ValueError(f"fell must be (B,) = ({batch[0]},), got {np.shape(episodes.fell)}")
    return times, batch[0]


def fitness_terms(episodes: Episodes, exponents: Exponents | None = None) -> FitnessTerms:
    """Eq. 18–21 for every episode of the batch; fallen episodes score :data:`FALL`.

    Non-finite attitude or speed in an episode that did not fall is a ValueError (the
    twin diverged; that is a bug to see, not a score).
    """
    beta = exponents or Exponents()
    times, _ = _check(episodes)
    fell = np.asarray(episodes.fell, dtype=bool)
    speed = np.asarray(episodes.forward_speed, dtype=float)
    factors = []
    for name, b in (("pitch", beta.pitch), ("roll", beta.roll), ("yaw", beta.yaw)):
        angle = np.asarray(getattr(episodes, name), dtype=float)
        if not np.all(np.isfinite(angle[~fell])):
            raise ValueError(f"{name} has non-finite samples in an episode that did not fall")
        with np.errstate(invalid="ignore"):
            factors.append((1.0 / (1.0 + mean_abs(times, angle))) ** b)
    if not np.all(np.isfinite(speed[~fell])):
        raise ValueError("forward_speed is non-finite in an episode that did not fall")
    score = np.where(fell, FALL, speed * factors[0] * factors[1] * factors[2])
    return FitnessTerms(score, speed, factors[0], factors[1], factors[2])


def fitness(episodes: Episodes, exponents: Exponents | None = None) -> FloatArray:
    """Eq. 18 per episode, (B,): V̄·∇_P·∇_R·∇_Y, −inf for a fall."""
    return fitness_terms(episodes, exponents).fitness
