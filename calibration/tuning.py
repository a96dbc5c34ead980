"""Tuning the vestibular feedback gains k_p, k_r, k_y with DE in the twin (§4.2, §5.2).

Each DE generation is one call of :func:`calibration.episode.run_episodes` with the whole
population as the batch (one individual's gains per row, docs/design.md §3); its fitness is
Eq. 18–21 (:mod:`calibration.fitness`). Every evaluation uses the same episode seed, so
the landscape DE sees is deterministic and Eq. 17's comparisons are fair. Defaults are
Table III (F = 3.0, CR = 0.9, G = 70, N = 30) with 10 s episodes on flat ground.

The paper gives no search range. Table IV's gains lie in 0.12…0.93; in the twin the
walk's best gains lie beyond the old box [0, 1.5]: in [0, 4] DE's best was k_p = 3.74
(at the bound), in [0, 8] k_r = 6.56 (fitness 0.0822 against Table IV's 0.072 m/s over
15 s), and on the slope device k_r = 10 was the only roll gain that carried a trot with
Table V's k_y across it (docs/twin.md), so the box here is [0, 16] for each gain (k_p,
k_r in rad of thigh per rad of attitude, k_y in stride fraction per rad); negative gains
would turn the reflex into a positive feedback.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from calibration.de import (
    CR_PAPER,
    F_PAPER,
    GENERATIONS_PAPER,
    POPULATION_PAPER,
    DEResult,
    Generation,
    differential_evolution,
)
from calibration.episode import DescribedRobot, Robot, run_episodes
from calibration.fitness import fitness
from controllers.feedback import FeedbackGains

FloatArray = npt.NDArray[np.float64]

BOUNDS: tuple[tuple[float, float], ...] = ((0.0, 16.0), (0.0, 16.0), (0.0, 16.0))
EPISODE_S = 10.0


@dataclass(frozen=True)
class TuneResult:
    """The best gains, their fitness, and the run that found them."""

    robot: str
    gait: str
    kp: float
    kr: float
    ky: float
    fitness: float
    de: DEResult
    episode: float  # [s]
    seed: int
    wall: float  # [s]

    @property
    def history(self) -> tuple[Generation, ...]:
        return self.de.history


def gains_objective(robot: Robot | DescribedRobot, gait: str, episode: float, seed: int,
                    terrain: str = "flat") -> Callable[[FloatArray], FloatArray]:
    """Fitness of a population of (k_p, k_r, k_y) rows: one batched episode run."""
    def objective(x: FloatArray) -> FloatArray:
        gains = FeedbackGains(x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy())
        result = run_episodes(robot, gait, gains, batch=x.shape[0], duration=episode,
                              seed=seed, terrain=terrain)
        return fitness(result)

    return objective


def tune(robot: Robot | DescribedRobot, gait: str, *, generations: int = GENERATIONS_PAPER,
         population: int = POPULATION_PAPER, episode: float = EPISODE_S, seed: int = 0,
         terrain: str = "flat", bounds: Sequence[tuple[float, float]] = BOUNDS,
         on_generation: Callable[[Generation], None] | None = None) -> TuneResult:
    """DE over the feedback gains of ``gait`` on ``robot`` (module docstring).

    ``episode`` is each evaluation's length [s]; ``seed`` seeds DE and the episodes.
    Raises ValueError on bad arguments (before any episode runs, for the DE ones).
    """
    if not (isinstance(episode, int | float) and math.isfinite(episode) and episode > 0.0):
        raise ValueError(f"episode must be a positive number of seconds, got {episode!r}")
    start = time.perf_counter()
    result = differential_evolution(
        gains_objective(robot, gait, float(episode), seed, terrain), bounds,
        f=F_PAPER, cr=CR_PAPER, generations=generations, population=population, seed=seed,
        on_generation=on_generation)
    kp, kr, ky = (float(v) for v in result.x)
    kind = robot.kind if isinstance(robot, DescribedRobot) else robot
    return TuneResult(kind, gait, kp, kr, ky, result.fitness, result, float(episode), seed,
                      time.perf_counter() - start)


def history_csv(history: Sequence[Generation]) -> str:
    """The per-generation fitness history as CSV (one row per generation)."""
    lines = ["generation,evaluations,best,mean,worst,failed,kp,kr,ky"]
    for g in history:
        kp, kr, ky = g.best_x
        lines.append(f"{g.index},{g.evaluations},{g.best:.6g},{g.mean:.6g},{g.worst:.6g},"
                     f"{g.failed},{kp:.6g},{kr:.6g},{ky:.6g}")
    return "\n".join(lines) + "\n"


def plot_history(history: Sequence[Generation], path: Path, title: str) -> Path:
    """Fig. 16: best and mean fitness per generation, to a PNG at ``path`` (Agg canvas,
    no pyplot, no global backend)."""
    fig = Figure(figsize=(6.4, 3.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    gens = [g.index for g in history]
    ax.plot(gens, [g.best for g in history], label="best", color="tab:red")
    ax.plot(gens, [g.mean for g in history], label="mean (finite)", color="tab:blue", alpha=0.7)
    ax.fill_between(gens, [g.worst for g in history], [g.best for g in history],
                    color="tab:blue", alpha=0.12, label="population range")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness, Eq. 18 [m/s]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    return path
