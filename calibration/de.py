"""Differential evolution as the paper writes it (§4.2.1, Eq. 14–17; Storn and Price [51]).

Maximises a batched objective ``f(X) -> (N,)`` over a box ``[lower, upper]`` of
dimension d. One generation is one objective call on the whole population (docs/design.md §3):

    Eq. 14  x_ij(0) = rand_ij(0, 1)·(x_j^U − x_j^L) + x_j^L                       (init)
    Eq. 15  h_ij = x_{p1 j} + F·(x_{p2 j} − x_{p3 j}),  i, p1, p2, p3 all distinct (mutation)
    Eq. 16  v_ij = h_ij if rand_ij ≤ CR else x_ij                               (crossover)
    Eq. 17  x_i ← v_i if f(v_i) > f(x_i) else x_i                               (selection)

Every trial of a generation is built from the population of the previous one and then
selected all at once ("deferred" updating in scipy's words), which is what lets the
whole population run as one batch. Defaults are Table III: F = 3.0, CR = 0.9, G = 70,
N = 30.

Choices the paper leaves open, made here:

- **Crossover has no forced gene.** Eq. 16 is taken as printed: Storn and Price's j_rand
  (one gene always from h) is absent, so with probability (1 − CR)^d a trial equals its
  target (0.1 % for CR = 0.9, d = 3) and that evaluation is spent on a copy.
- **Bounds.** A mutant gene outside [x^L, x^U] is redrawn uniformly inside the box, as
  Eq. 14 draws it (scipy does the same). Clipping would pile trials on the faces.
- **F = 3.0.** Storn and Price use F ∈ (0, 2]; scipy refuses F ≥ 2. With F = 3 a mutant
  steps three times the spread of two random members, so while the population is still
  spread most mutant genes land outside the box and are redrawn: early generations act
  as a uniform random search with greedy selection (Eq. 17 never loses the best). As the
  population contracts the steps shrink with it, but three times the spread overshoots
  every basin, so the final approach is slower and less precise than with F ≈ 0.5 on
  smooth problems — the behaviour tests/calibration/test_calib_de.py measures. For three
  feedback gains and 30 × 70 evaluations this is ample.
- **Failures.** An objective may return −inf for a failed evaluation (a fall); it loses
  every comparison. NaN is refused.

A run can be stopped after any generation and continued: :class:`DEState` is the
population, its fitness, the generator's state and the history after a generation
(``on_state`` receives it), and ``resume=`` continues from it exactly as if the run had
never stopped — every random draw comes from the one generator, in generation order,
never from the objective, so where and in which order the objective's work ran cannot
change the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Objective = Callable[[FloatArray], npt.ArrayLike]

F_PAPER, CR_PAPER, GENERATIONS_PAPER, POPULATION_PAPER = 3.0, 0.9, 70, 30  # Table III


@dataclass(frozen=True)
class Generation:
    """Statistics of one generation's population (after selection).

    ``index`` 0 is the initial population (Eq. 14); ``best_x`` the best member so far,
    ``best`` its fitness; ``mean`` and ``worst`` are over the members with finite fitness
    (NaN if none); ``failed`` counts members at −inf; ``evaluations`` is the running total.
    """

    index: int
    best: float
    best_x: tuple[float, ...]
    mean: float
    worst: float
    failed: int
    evaluations: int


@dataclass(frozen=True)
class DEResult:
    """The best point, its fitness, and one :class:`Generation` per generation (G + 1)."""

    x: FloatArray
    fitness: float
    history: tuple[Generation, ...]
    population: FloatArray  # (N, d), final
    population_fitness: FloatArray  # (N,)

    @property
    def evaluations(self) -> int:
        return self.history[-1].evaluations


@dataclass(frozen=True)
class DEState:
    """A run after generation ``history[-1].index``: the population ``x`` (N, d), its
    fitness (N,), the generator's ``rng`` state (numpy's ``bit_generator.state``) and the
    history so far. :meth:`to_json` / :meth:`from_json` round-trip it exactly (floats as
    their shortest repr, −inf as ``-Infinity``)."""

    x: FloatArray
    fit: FloatArray
    rng: dict[str, Any]
    history: tuple[Generation, ...]

    @property
    def generation(self) -> int:
        return self.history[-1].index

    def to_json(self) -> dict[str, Any]:
        return {"x": self.x.tolist(), "fit": self.fit.tolist(), "rng": self.rng,
                "history": [asdict(g) for g in self.history]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> DEState:
        """The state :meth:`to_json` wrote; KeyError, TypeError or ValueError if ``data``
        is not one."""
        history = tuple(Generation(**{**g, "best_x": tuple(g["best_x"])})
                        for g in data["history"])
        x, fit = np.asarray(data["x"], dtype=float), np.asarray(data["fit"], dtype=float)
        if not history or x.ndim != 2 or fit.shape != (x.shape[0],):
            raise ValueError("a DE state needs a history and an (N, d) population with N "
                             "fitness values")
        return cls(x, fit, dict(data["rng"]), history)


def _check(lower: FloatArray, upper: FloatArray, *, f: float, cr: float, generations: int,
           population: int) -> None:
    if lower.ndim != 1 or lower.shape != upper.shape or lower.size == 0:
        raise ValueError(f"bounds must be two equal-length 1-D sequences, got shapes "
                         f"{lower.shape} and {upper.shape}")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError("bounds must be finite")
    if not np.all(lower < upper):
        raise ValueError(f"every lower bound must be < its upper bound, got {lower} / {upper}")
    if not (math.isfinite(f) and f > 0.0):
        raise ValueError(f"F must be a finite number > 0, got {f!r}")
    if not (math.isfinite(cr) and 0.0 <= cr <= 1.0):
        raise ValueError(f"CR must be in [0, 1], got {cr!r}")
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 0:
        raise ValueError(f"generations must be an int ≥ 0, got {generations!r}")
    if isinstance(population, bool) or not isinstance(population, int) or population < 4:
        raise ValueError(f"population must be an int ≥ 4 (Eq. 15 needs i, p1, p2, p3 "
                         f"distinct), got {population!r}")


def _evaluate(objective: Objective, x: FloatArray) -> FloatArray:
    values = np.asarray(objective(x.copy()), dtype=float)
    if values.shape != (x.shape[0],):
        raise ValueError(f"objective must return shape ({x.shape[0]},), got {values.shape}")
    if np.any(np.isnan(values)) or np.any(values == np.inf):
        raise ValueError("objective returned NaN or +inf (use -inf for a failure)")
    return values


def _partners(rng: np.random.Generator, n: int) -> npt.NDArray[np.intp]:
    """(n, 3) indices p1, p2, p3, distinct from each other and from the row index i."""
    # Draw 3 of the n − 1 others without replacement, then skip over i.
    keys = rng.random((n, n - 1))
    picks = np.argpartition(keys, 2, axis=1)[:, :3]
    rows = np.arange(n)[:, None]
    return picks + (picks >= rows)


def _stats(index: int, x: FloatArray, fit: FloatArray, evaluations: int) -> Generation:
    best = int(np.argmax(fit))
    finite = fit[np.isfinite(fit)]
    return Generation(
        index=index,
        best=float(fit[best]),
        best_x=tuple(float(v) for v in x[best]),
        mean=float(finite.mean()) if finite.size else math.nan,
        worst=float(finite.min()) if finite.size else math.nan,
        failed=int(fit.size - finite.size),
        evaluations=evaluations,
    )


def _report(generation: Generation, x: FloatArray, fit: FloatArray, *,
            rng: np.random.Generator, history: list[Generation],
            on_generation: Callable[[Generation], None] | None,
            on_state: Callable[[DEState], None] | None) -> None:
    if on_state is not None:
        on_state(DEState(x.copy(), fit.copy(), dict(rng.bit_generator.state), tuple(history)))
    if on_generation is not None:
        on_generation(generation)


def differential_evolution(
    objective: Objective,
    bounds: Sequence[tuple[float, float]],
    *,
    f: float = F_PAPER,
    cr: float = CR_PAPER,
    generations: int = GENERATIONS_PAPER,
    population: int = POPULATION_PAPER,
    seed: int = 0,
    on_generation: Callable[[Generation], None] | None = None,
    on_state: Callable[[DEState], None] | None = None,
    resume: DEState | None = None,
) -> DEResult:
    """Maximise ``objective`` over ``bounds`` with Eq. 14–17 (module docstring).

    ``objective`` takes an (N, d) array of points and returns N fitness values (higher is
    better, −inf a failure). ``bounds`` is d pairs (lower, upper) in the parameters'
    units. ``f`` is the scaling factor F, ``cr`` the crossover probability CR,
    ``generations`` G (mutation–crossover–selection rounds after the initial population),
    ``population`` N. The same ``seed`` gives the same run. ``on_generation`` is called
    with each generation's statistics (progress bars), ``on_state`` with the state after
    it (checkpoints). ``resume`` continues the run that produced it (same arguments),
    from the generation after its last. Costs N·(G + 1) evaluations in G + 1 objective
    calls. Raises ValueError on bad arguments or objective output, before any call for
    the former.
    """
    box = np.asarray(bounds, dtype=float)
    if box.ndim != 2 or box.shape[1] != 2:
        raise ValueError(f"bounds must be a sequence of (lower, upper) pairs, got {bounds!r}")
    lower, upper = box[:, 0].copy(), box[:, 1].copy()
    _check(lower, upper, f=f, cr=cr, generations=generations, population=population)
    rng = np.random.default_rng(seed)
    n, d = population, lower.size
    span = upper - lower
    if resume is None:
        x = rng.random((n, d)) * span + lower  # Eq. 14
        fit = _evaluate(objective, x)
        history = [_stats(0, x, fit, n)]
        _report(history[-1], x, fit, rng=rng, history=history, on_generation=on_generation,
                on_state=on_state)
    else:
        if resume.x.shape != (n, d) or resume.generation > generations:
            raise ValueError(f"cannot resume a run of population {resume.x.shape[0]}, "
                             f"dimension {resume.x.shape[1]} after generation "
                             f"{resume.generation} as one of population {n}, dimension {d} "
                             f"and {generations} generations")
        x, fit, history = resume.x.copy(), resume.fit.copy(), list(resume.history)
        rng.bit_generator.state = resume.rng
    for g in range(history[-1].index + 1, generations + 1):
        p = _partners(rng, n)
        h = x[p[:, 0]] + f * (x[p[:, 1]] - x[p[:, 2]])  # Eq. 15
        outside = (h < lower) | (h > upper)
        h = np.where(outside, rng.random((n, d)) * span + lower, h)
        v = np.where(rng.random((n, d)) <= cr, h, x)  # Eq. 16
        trial_fit = _evaluate(objective, v)
        better = trial_fit > fit  # Eq. 17
        x = np.where(better[:, None], v, x)
        fit = np.where(better, trial_fit, fit)
        history.append(_stats(g, x, fit, n * (g + 1)))
        _report(history[-1], x, fit, rng=rng, history=history, on_generation=on_generation,
                on_state=on_state)
    best = int(np.argmax(fit))
    return DEResult(x[best].copy(), float(fit[best]), tuple(history), x, fit)
