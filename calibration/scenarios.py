"""Robust tuning: the fitness of one set of gains over many scenarios (issue 15).

Gains tuned on flat ground for one seed are fragile. A scenario set (TOML, a list of
``[[scenario]]`` tables) describes the episodes every individual runs instead; its
fitness is the weighted mean of Eq. 18 over them, and a fall in any scenario is a fall
(−inf, :data:`calibration.fitness.FALL`), as §4.2.2 counts a single episode's fall::

    [[scenario]]
    name = "rough-push"   # unique, for the reports
    weight = 2.0          # > 0 (default 1)
    terrain = "rough"     # flat | slope (the device of §5.3) | rough (default flat)
    seed = 7              # the episode seed: draws the rough ground (default the tune's)
    push = 0.3            # [m/s] Δv to the trunk's left (default 0: no push) ...
    push_at = 4.0         # [s] ... at this time (default half the episode)
    payload = 2.0         # [kg] a point mass at the trunk's centre (default 0)

Each robot ships a set, ``robust`` (:func:`shipped_scenarios_path`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from calibration.fitness import FALL

FloatArray = npt.NDArray[np.float64]

TERRAINS = ("flat", "slope", "rough")
_KEYS = ("name", "weight", "terrain", "seed", "push", "push_at", "payload")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class Scenario:
    """One episode every individual runs (module docstring); ``seed`` None is the tune's
    seed, ``push_at`` None half the episode."""

    name: str
    weight: float = 1.0
    terrain: str = "flat"
    seed: int | None = None
    push: float = 0.0  # [m/s]
    push_at: float | None = None  # [s]
    payload: float = 0.0  # [kg]

    def episode_seed(self, tune_seed: int) -> int:
        return tune_seed if self.seed is None else self.seed

    def push_of(self, episode: float) -> tuple[float, float] | None:
        """``(t, Δv)`` for :func:`calibration.episode.run_episodes`, None without a push."""
        if not self.push:
            return None
        return (episode / 2.0 if self.push_at is None else self.push_at, self.push)


FLAT = (Scenario("flat"),)  # what `gaitd tune` runs without --scenarios


def shipped_scenarios_path(robot: str) -> Path:
    """The ``robust`` scenario set shipped for ``robot`` (hexapod, quadruped)."""
    return Path(__file__).with_name("robust") / f"{robot}.toml"


def _number(where: str, key: str, value: Any, *, low: float, strict: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or value < low or (strict and value == low):
        bound = ">" if strict else "≥"
        raise ScenarioError(f"{where}: {key} must be a finite number {bound} {low:g}, "
                            f"got {value!r}")
    return float(value)


def _scenario(where: str, table: Any) -> Scenario:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: a scenario is a table, got {table!r}")
    unknown = sorted(set(table) - set(_KEYS))
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; known: {', '.join(_KEYS)}")
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: name must be a non-empty string, got {name!r}")
    where = f"{where} ({name})"
    terrain = table.get("terrain", "flat")
    if terrain not in TERRAINS:
        raise ScenarioError(f"{where}: unknown terrain {terrain!r}; known: "
                            f"{', '.join(TERRAINS)}")
    seed = table.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ScenarioError(f"{where}: seed must be an integer ≥ 0, got {seed!r}")
    push_at = table.get("push_at")
    if push_at is not None:
        push_at = _number(where, "push_at", push_at, low=0.0, strict=True)
        if not table.get("push"):
            raise ScenarioError(f"{where}: push_at without a push")
    return Scenario(
        name=name,
        weight=_number(where, "weight", table.get("weight", 1.0), low=0.0, strict=True),
        terrain=terrain,
        seed=seed,
        push=_number(where, "push", table.get("push", 0.0), low=-math.inf, strict=False),
        push_at=push_at,
        payload=_number(where, "payload", table.get("payload", 0.0), low=0.0, strict=False),
    )


def parse_scenarios(text: str, source: str = "<scenarios>") -> tuple[Scenario, ...]:
    """The scenarios of a TOML text (module docstring); ScenarioError naming ``source``
    and the entry if anything is wrong."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not TOML: {err}") from None
    extra = sorted(set(data) - {"scenario"})
    if extra:
        raise ScenarioError(f"{source}: unknown top-level key {extra[0]!r}; a scenario set "
                            f"is a list of [[scenario]] tables")
    tables = data.get("scenario")
    if not isinstance(tables, list) or not tables:
        raise ScenarioError(f"{source}: no [[scenario]] tables")
    scenarios = tuple(_scenario(f"{source}: scenario {i + 1}", t) for i, t in enumerate(tables))
    names = [s.name for s in scenarios]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"{source}: scenario name {twice[0]!r} appears more than once")
    return scenarios


def load_scenarios(path: Path) -> tuple[Scenario, ...]:
    """:func:`parse_scenarios` of the file at ``path`` (ScenarioError if unreadable)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: cannot read the scenario file: {err}") from None
    return parse_scenarios(text, str(path))


def check_episode(scenarios: Sequence[Scenario], episode: float) -> None:
    """ScenarioError if a scenario pushes at or after the end of an ``episode`` [s]."""
    for s in scenarios:
        push = s.push_of(episode)
        if push is not None and push[0] >= episode:
            raise ScenarioError(f"scenario {s.name!r}: push_at {push[0]:g} s is not before the "
                                f"end of the {episode:g} s episode")


def combine(per_scenario: FloatArray, scenarios: Sequence[Scenario]) -> FloatArray:
    """(S, N) Eq. 18 per scenario and individual → (N,): the weighted mean, −inf for an
    individual that fell in any scenario."""
    weights = np.array([s.weight for s in scenarios])
    fell = np.any(per_scenario == FALL, axis=0)
    with np.errstate(invalid="ignore"):
        mean = weights @ np.where(fell, 0.0, per_scenario) / weights.sum()
    result: FloatArray = np.where(fell, FALL, mean)
    return result
