"""Differential evolution (Eq. 14–17) against scipy on standard test functions; F = 3.0."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.optimize import differential_evolution as scipy_de

from calibration.de import Generation, _partners, differential_evolution

Fn = Callable[[np.ndarray], np.ndarray]


def sphere(x: np.ndarray) -> np.ndarray:
    return np.asarray(np.sum(x**2, axis=-1))


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return np.asarray(np.sum(100 * (x[..., 1:] - x[..., :-1] ** 2) ** 2
                             + (1 - x[..., :-1]) ** 2, axis=-1))


def rastrigin(x: np.ndarray) -> np.ndarray:
    return np.asarray(10 * x.shape[-1] + np.sum(x**2 - 10 * np.cos(2 * np.pi * x), axis=-1))


def ackley(x: np.ndarray) -> np.ndarray:
    return np.asarray(-20 * np.exp(-0.2 * np.sqrt(np.mean(x**2, axis=-1)))
                      - np.exp(np.mean(np.cos(2 * np.pi * x), axis=-1)) + 20 + math.e)


PROBLEMS = [
    ("sphere", sphere, [(-5.0, 5.0)] * 3, 0.0),
    ("rosenbrock", rosenbrock, [(-2.0, 2.0)] * 2, 1.0),
    ("rastrigin", rastrigin, [(-5.12, 5.12)] * 3, 0.0),
    ("ackley", ackley, [(-5.0, 5.0)] * 3, 0.0),
]


@pytest.mark.parametrize(("name", "fn", "bounds", "optimum"), PROBLEMS,
                         ids=[p[0] for p in PROBLEMS])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_finds_the_optimum_like_scipy(name: str, fn: Fn, bounds: list[tuple[float, float]],
                                      optimum: float, seed: int) -> None:
    # F = 0.5 is Storn and Price's usual scale; the paper's F = 3.0 is tested below.
    ours = differential_evolution(lambda x: -fn(x), bounds, f=0.5, generations=300, seed=seed)
    theirs = scipy_de(lambda x: fn(x.T), bounds, vectorized=True, updating="deferred", rng=seed,
                      tol=0, maxiter=300)
    assert np.abs(ours.x - optimum).max() < 1e-4, name
    assert np.abs(theirs.x - optimum).max() < 1e-4, name
    assert -ours.fitness == pytest.approx(theirs.fun, abs=1e-6)


def test_paper_defaults_find_the_basin_and_f3_is_coarser_than_f05() -> None:
    # Table III on a 3-D sphere: F = 3 mostly redraws mutants inside the box (module
    # docstring), so it gets near the optimum but not as close as F = 0.5 does.
    coarse = [differential_evolution(lambda x: -sphere(x), [(-5.0, 5.0)] * 3, seed=s)
              for s in range(5)]
    fine = [differential_evolution(lambda x: -sphere(x), [(-5.0, 5.0)] * 3, f=0.5, seed=s)
            for s in range(5)]
    assert all(r.evaluations == 30 * 71 and len(r.history) == 71 for r in coarse)
    assert max(np.abs(r.x).max() for r in coarse) < 0.5  # box half-width 5
    assert np.median([-r.fitness for r in fine]) < 1e-3 * np.median([-r.fitness for r in coarse])


def test_population_stays_in_bounds_and_history_never_gets_worse() -> None:
    seen: list[np.ndarray] = []

    def objective(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return -rastrigin(x)

    bounds = [(-1.0, 2.0), (0.5, 0.75), (-3.0, -2.0)]
    result = differential_evolution(objective, bounds, f=3.0, generations=20, population=12,
                                    seed=4)
    calls = np.array(seen)
    assert calls.shape == (21, 12, 3)  # one batched call per generation (docs/design.md §3)
    low, high = np.array(bounds).T
    assert np.all(calls >= low) and np.all(calls <= high)
    best = [g.best for g in result.history]
    assert best == sorted(best)
    assert all(g.worst <= g.mean <= g.best for g in result.history)
    assert result.history[-1].best_x == tuple(result.x)
    assert result.fitness == result.history[-1].best == result.population_fitness.max()


def test_same_seed_same_run_other_seed_other_run() -> None:
    def run(seed: int) -> np.ndarray:
        return differential_evolution(lambda x: -sphere(x), [(-1.0, 1.0)] * 2,
                                      generations=5, population=8, seed=seed).population

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


@pytest.mark.parametrize("n", [4, 5, 30])
def test_mutation_partners_are_distinct_from_each_other_and_the_target(n: int) -> None:
    drawn = set()
    for seed in range(200):
        for i, row in enumerate(_partners(np.random.default_rng(seed), n)):
            assert len({i, *row.tolist()}) == 4
            drawn.update(row.tolist())
    assert drawn == set(range(n))


def test_failures_lose_and_are_counted() -> None:
    def objective(x: np.ndarray) -> np.ndarray:
        return np.where(x[:, 0] > 0.0, -np.inf, -sphere(x - np.array([-0.5, 0.0])))

    generations: list[Generation] = []
    result = differential_evolution(objective, [(-1.0, 1.0)] * 2, generations=30,
                                    population=10, seed=1, on_generation=generations.append)
    assert result.x[0] <= 0.0 and math.isfinite(result.fitness)
    assert generations[0].failed > 0 and len(generations) == 31
    assert generations[-1].failed <= generations[0].failed


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"bounds": [(1.0, 0.0)]}, "lower bound must be < its upper"),
    ({"bounds": [(0.0, math.inf)]}, "bounds must be finite"),
    ({"bounds": []}, "bounds must be"),
    ({"bounds": [1.0, 2.0]}, "sequence of \\(lower, upper\\) pairs"),
    ({"f": 0.0}, "F must be a finite number > 0"),
    ({"f": math.nan}, "F must be"),
    ({"cr": 1.5}, "CR must be in \\[0, 1\\]"),
    ({"generations": -1}, "generations must be an int ≥ 0"),
    ({"generations": 2.5}, "generations must be"),
    ({"population": 3}, "population must be an int ≥ 4"),
])
def test_bad_arguments_are_refused_before_any_evaluation(kwargs: dict[str, object],
                                                         message: str) -> None:
    calls: list[int] = []

    def objective(x: np.ndarray) -> np.ndarray:
        calls.append(1)
        return -sphere(x)

    args: dict[str, object] = {"bounds": [(0.0, 1.0)], **kwargs}
    bounds = args.pop("bounds")
    with pytest.raises(ValueError, match=message):
        differential_evolution(objective, bounds, **args)  # type: ignore[arg-type]
    assert calls == []


@pytest.mark.parametrize(("output", "message"), [
    (lambda x: np.zeros(len(x) + 1), "objective must return shape"),
    (lambda x: np.full(len(x), np.nan), "NaN or \\+inf"),
    (lambda x: np.full(len(x), np.inf), "NaN or \\+inf"),
])
def test_bad_objective_output_is_a_clear_error(output: Fn, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        differential_evolution(output, [(0.0, 1.0)], generations=2, population=4)
