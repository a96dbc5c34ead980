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

Robust tuning (issue 15): with a scenario set (:mod:`calibration.scenarios`) every
individual runs every scenario, and its fitness is their weighted mean (a fall in any is
a fall). The episodes run on an :class:`Executor`: :class:`LocalExecutor` in this
process, one batch per scenario, or :class:`calibration.cluster.RayExecutor` on a Ray
cluster. An episode's result depends only on its gains, its scenario and the seed —
MuJoCo's batch rows are independent, so a row scores the same in any batch (a test) —
and DE draws nothing from the objective, so the run does not depend on where its
episodes ran. ``checkpoint`` saves the DE state after every generation (one JSON file
per generation) and ``resume`` continues from the last one exactly.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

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
    DEState,
    Generation,
    differential_evolution,
)
from calibration.episode import DescribedRobot, Robot, run_episodes
from calibration.fitness import fitness
from calibration.scenarios import Scenario, check_episode, combine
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


@dataclass(frozen=True)
class EpisodeSpec:
    """What every episode of a tune shares: the robot, gait, length [s], seed (of DE, and
    of each scenario's episode unless it names its own) and the scenarios."""

    robot: Robot | DescribedRobot
    gait: str
    episode: float
    seed: int
    scenarios: tuple[Scenario, ...]


def scenario_fitness(spec: EpisodeSpec, scenario: int, x: FloatArray,
                     threads: int | None = None) -> FloatArray:
    """Eq. 18 of each row (k_p, k_r, k_y) of ``x`` in ``spec.scenarios[scenario]``: one
    batched episode run on ``threads`` (default one per CPU), a pure function of its
    arguments but ``threads``, which changes nothing."""
    s = spec.scenarios[scenario]
    gains = FeedbackGains(x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy())
    result = run_episodes(spec.robot, spec.gait, gains, batch=x.shape[0],
                          duration=spec.episode, seed=s.episode_seed(spec.seed),
                          terrain=s.terrain, payload=s.payload, push=s.push_of(spec.episode),
                          threads=threads)
    return fitness(result)


class Executor(Protocol):
    """Runs a population's episodes: ``evaluate(x)`` → (S, N) Eq. 18 per scenario and
    individual, exactly :func:`scenario_fitness`'s values wherever they ran."""

    @property
    def workers(self) -> int: ...

    def evaluate(self, x: FloatArray) -> FloatArray: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None: ...


class LocalExecutor:
    """Every scenario one batched run of the whole population in this process."""

    workers = 1

    def __init__(self, spec: EpisodeSpec) -> None:
        self._spec = spec

    def evaluate(self, x: FloatArray) -> FloatArray:
        return np.stack([scenario_fitness(self._spec, s, x)
                         for s in range(len(self._spec.scenarios))])

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        return None


ExecutorFactory = Callable[[EpisodeSpec], Executor]


def gains_objective(robot: Robot | DescribedRobot, gait: str, episode: float, seed: int,
                    terrain: str = "flat") -> Callable[[FloatArray], FloatArray]:
    """Fitness of a population of (k_p, k_r, k_y) rows on one ground, in this process."""
    spec = EpisodeSpec(robot, gait, episode, seed, (Scenario(terrain, terrain=terrain),))
    executor = LocalExecutor(spec)
    return lambda x: combine(executor.evaluate(x), spec.scenarios)


def _run_key(spec: EpisodeSpec, population: int, bounds: Sequence[tuple[float, float]]
             ) -> dict[str, Any]:
    """What a checkpoint must match to be resumed (not G: a resumed run may go further)."""
    robot = spec.robot if isinstance(spec.robot, str) else spec.robot.kind
    return {"robot": robot, "gait": spec.gait, "episode": spec.episode, "seed": spec.seed,
            "population": population, "bounds": [list(b) for b in bounds],
            "scenarios": [asdict(s) for s in spec.scenarios]}


class CheckpointError(ValueError):
    """A checkpoint directory that cannot be resumed, or must not be overwritten."""


def checkpoints(directory: Path) -> list[Path]:
    """The generation files in ``directory``, oldest first."""
    return sorted(directory.glob("generation-*.json"))


def save_checkpoint(directory: Path, key: dict[str, Any], state: DEState) -> Path:
    """``state`` as ``directory/generation-NNNN.json``, written whole or not at all."""
    path = directory / f"generation-{state.generation:04d}.json"
    partial = path.with_suffix(".partial")
    partial.write_text(json.dumps({"run": key, "state": state.to_json()}), encoding="utf-8")
    partial.replace(path)
    return path


def load_checkpoint(directory: Path, key: dict[str, Any]) -> DEState:
    """The last state saved in ``directory``; ValueError if there is none or it is of
    another run (its arguments differ from ``key``)."""
    files = checkpoints(directory)
    if not files:
        raise CheckpointError(f"nothing to resume: {directory} holds no generation-*.json")
    try:
        saved = json.loads(files[-1].read_text(encoding="utf-8"))
        state = DEState.from_json(saved["state"])
        run = saved["run"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{files[-1]} is not a tune checkpoint: {err}") from None
    if run != key:
        differs = sorted(k for k in key.keys() | run.keys() if run.get(k) != key.get(k))
        raise CheckpointError(f"{directory} is a checkpoint of another tune: its "
                         f"{', '.join(differs)} differ(s) from this one's")
    return state


def tune(robot: Robot | DescribedRobot, gait: str, *, generations: int = GENERATIONS_PAPER,
         population: int = POPULATION_PAPER, episode: float = EPISODE_S, seed: int = 0,
         terrain: str = "flat", scenarios: Sequence[Scenario] | None = None,
         bounds: Sequence[tuple[float, float]] = BOUNDS,
         executor: ExecutorFactory = LocalExecutor, checkpoint: Path | None = None,
         resume: bool = False,
         on_generation: Callable[[Generation], None] | None = None) -> TuneResult:
    """DE over the feedback gains of ``gait`` on ``robot`` (module docstring).

    ``episode`` is each evaluation's length [s]; ``seed`` seeds DE and the episodes;
    ``scenarios`` (default one on ``terrain``) are what each individual runs, on
    ``executor``. ``checkpoint`` is a directory to save every generation in; ``resume``
    continues the run saved there (it must have the same arguments but G). Raises
    ValueError on bad arguments (before any episode runs).
    """
    if not (isinstance(episode, int | float) and math.isfinite(episode) and episode > 0.0):
        raise ValueError(f"episode must be a positive number of seconds, got {episode!r}")
    chosen = tuple(scenarios) if scenarios is not None else (Scenario(terrain, terrain=terrain),)
    check_episode(chosen, float(episode))
    spec = EpisodeSpec(robot, gait, float(episode), seed, chosen)
    key = _run_key(spec, population, bounds)
    state = None
    if resume:
        if checkpoint is None:
            raise CheckpointError("resume needs the checkpoint directory of the run to continue")
        state = load_checkpoint(checkpoint, key)
    elif checkpoint is not None and checkpoints(checkpoint):
        raise CheckpointError(f"{checkpoint} already holds a tune's checkpoints; resume it or "
                         f"choose an empty directory")

    def save(s: DEState) -> None:
        if checkpoint is not None:
            save_checkpoint(checkpoint, key, s)

    start = time.perf_counter()
    with executor(spec) as runner:
        result = differential_evolution(
            lambda x: combine(runner.evaluate(x), chosen), bounds,
            f=F_PAPER, cr=CR_PAPER, generations=generations, population=population,
            seed=seed, on_generation=on_generation, on_state=save, resume=state)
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
