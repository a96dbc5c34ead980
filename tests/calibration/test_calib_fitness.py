"""Motion fitness (Eq. 18–21) on hand-made episodes: factors, exponents, falls, bad input."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from calibration.fitness import FALL, Exponents, fitness, fitness_terms, mean_abs


@dataclass(frozen=True)
class Episodes:
    times: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    yaw: np.ndarray
    forward_speed: np.ndarray
    fell: np.ndarray


def _episodes(b: int = 3, t: int = 101) -> Episodes:
    times = np.linspace(0.0, 10.0, t)
    zero = np.zeros((b, t))
    return Episodes(times, zero, zero, zero, np.full(b, 0.1), np.zeros(b, dtype=bool))


def test_level_episode_scores_its_speed() -> None:
    assert np.allclose(fitness(_episodes()), 0.1)


def test_hand_computed_factors() -> None:
    ep = _episodes(b=2)
    # Row 0: |pitch| 0.2 throughout, |roll| 0.1 as a ±0.1 square-ish wave, yaw 0.
    # Row 1: yaw ramps 0 → 0.5 rad, whose time average is 0.25.
    pitch = np.zeros((2, ep.times.size))
    pitch[0] = -0.2
    roll = np.zeros_like(pitch)
    roll[0] = 0.1 * np.where(np.arange(ep.times.size) % 2, 1.0, -1.0)
    yaw = np.zeros_like(pitch)
    yaw[1] = np.linspace(0.0, 0.5, ep.times.size)
    ep = replace(ep, pitch=pitch, roll=roll, yaw=yaw, forward_speed=np.array([0.2, 0.3]))
    terms = fitness_terms(ep)
    assert terms.pitch == pytest.approx([1 / 1.2, 1.0])
    assert terms.roll == pytest.approx([1 / 1.1, 1.0])
    assert terms.yaw == pytest.approx([1.0, 1 / 1.25])
    assert terms.fitness == pytest.approx([0.2 / 1.2 / 1.1, 0.3 / 1.25])
    assert terms.speed == pytest.approx([0.2, 0.3])


def test_exponents_weigh_each_angle() -> None:
    ep = _episodes(b=1)
    ep = replace(ep, pitch=np.full((1, ep.times.size), 0.5), roll=np.full((1, ep.times.size),
                                                                           0.25))
    assert fitness(ep, Exponents(pitch=2.0, roll=0.0, yaw=5.0)) == pytest.approx(0.1 / 1.5**2)
    assert fitness(ep, Exponents(0.0, 0.0, 0.0)) == pytest.approx(0.1)


def test_the_time_average_follows_uneven_sampling() -> None:
    times = np.array([0.0, 1.0, 10.0])
    angle = np.array([[0.0, 1.0, 1.0]])  # 0.5 over the first second, 1 for nine
    assert mean_abs(times, angle) == pytest.approx([(0.5 + 9.0) / 10.0])


def test_a_fall_scores_below_any_episode_that_stayed_up() -> None:
    ep = replace(_episodes(), forward_speed=np.array([0.5, -0.3, 0.1]),
                 fell=np.array([True, False, False]))
    scores = fitness(ep)
    assert scores[0] == FALL == -math.inf
    assert scores[1] < 0.0 < scores[2]
    assert np.argsort(scores).tolist() == [0, 1, 2]


def test_a_fallen_episode_may_carry_nan_samples() -> None:
    ep = _episodes(b=2)
    pitch = ep.pitch.copy()
    pitch[0, 50:] = np.nan
    ep = replace(ep, pitch=pitch, forward_speed=np.array([np.nan, 0.1]),
                 fell=np.array([True, False]))
    assert fitness(ep).tolist() == [-math.inf, pytest.approx(0.1)]


@pytest.mark.parametrize(("change", "message"), [
    ({"times": np.zeros(101)}, "strictly increasing"),
    ({"times": np.array([0.0])}, "strictly increasing"),
    ({"pitch": np.zeros((3, 100))}, r"pitch must be \(B, T\) = \(3, 101\)"),
    ({"yaw": np.zeros((2, 101))}, "yaw must be"),
    ({"fell": np.zeros(2, dtype=bool)}, r"fell must be \(B,\)"),
    ({"forward_speed": np.zeros((3, 1))}, r"forward_speed must be \(B,\)"),
    ({"roll": np.full((3, 101), np.nan)}, "roll has non-finite samples"),
    ({"forward_speed": np.array([0.1, np.inf, 0.1])}, "forward_speed is non-finite"),
])
def test_malformed_episodes_are_refused(change: dict[str, np.ndarray], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        fitness(replace(_episodes(), **change))


@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, True])
def test_bad_exponents_are_refused(value: float) -> None:
    with pytest.raises(ValueError, match="β_roll must be a finite number ≥ 0"):
        Exponents(roll=value)
