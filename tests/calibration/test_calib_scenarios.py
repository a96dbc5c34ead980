"""Robust tuning's scenarios: the file format and its errors, the weighted mean with a
fall in any scenario a fall, scenarios that change the episodes, rows that score the same
in any batch split (what lets an executor split a population), and ``gaitd tune
--scenarios``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from calibration.episode import run_episodes
from calibration.fitness import FALL
from calibration.scenarios import (
    Scenario,
    ScenarioError,
    combine,
    load_scenarios,
    parse_scenarios,
    shipped_scenarios_path,
)
from calibration.tuning import EpisodeSpec, scenario_fitness, tune
from controllers.feedback import FeedbackGains
from firmware_host.cli import main

GOOD = """
[[scenario]]
name = "flat"
weight = 2

[[scenario]]
name = "rough-push"
terrain = "rough"
seed = 7
push = 0.1
push_at = 0.4
payload = 0.5
"""


def test_a_scenario_file_reads_with_its_defaults() -> None:
    flat, rough = parse_scenarios(GOOD)
    assert flat == Scenario("flat", weight=2.0)
    assert rough == Scenario("rough-push", 1.0, "rough", 7, 0.1, 0.4, 0.5)
    assert flat.episode_seed(3) == 3 and rough.episode_seed(3) == 7
    assert flat.push_of(2.0) is None and rough.push_of(2.0) == (0.4, 0.1)
    assert Scenario("p", push=-0.2).push_of(3.0) == (1.5, -0.2)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_every_robot_ships_a_robust_set(robot: str) -> None:
    scenarios = load_scenarios(shipped_scenarios_path(robot))
    assert {s.terrain for s in scenarios} == {"flat", "slope", "rough"}
    assert any(s.push > 0 for s in scenarios) and any(s.push < 0 for s in scenarios)
    assert any(s.payload > 0 for s in scenarios)
    assert len({s.episode_seed(0) for s in scenarios if s.terrain == "rough"}) >= 2


@pytest.mark.parametrize(("text", "message"), [
    ("", "no [[scenario]] tables"),
    ("scenario = 3", "no [[scenario]] tables"),
    ("[[scenario]\n", "not TOML"),
    ("[other]\n[[scenario]]\nname = 'a'", "unknown top-level key 'other'"),
    ("[[scenario]]\nweight = 1", "scenario 1: name must be a non-empty string"),
    ("[[scenario]]\nname = 'a'\nwieght = 1", "scenario 1: unknown key 'wieght'; known: name"),
    ("[[scenario]]\nname = 'a'\nterrain = 'ice'", "(a): unknown terrain 'ice'; known: flat"),
    ("[[scenario]]\nname = 'a'\nweight = 0", "(a): weight must be a finite number > 0"),
    ("[[scenario]]\nname = 'a'\nweight = nan", "(a): weight must be a finite number > 0"),
    ("[[scenario]]\nname = 'a'\nweight = true", "(a): weight must be a finite number > 0"),
    ("[[scenario]]\nname = 'a'\npayload = -1", "(a): payload must be a finite number ≥ 0"),
    ("[[scenario]]\nname = 'a'\nseed = -1", "(a): seed must be an integer ≥ 0"),
    ("[[scenario]]\nname = 'a'\nseed = 1.5", "(a): seed must be an integer ≥ 0"),
    ("[[scenario]]\nname = 'a'\npush = inf", "(a): push must be a finite number"),
    ("[[scenario]]\nname = 'a'\npush_at = 1", "(a): push_at without a push"),
    ("[[scenario]]\nname = 'a'\npush = 0.1\npush_at = 0", "(a): push_at must be a finite"),
    ("[[scenario]]\nname = 'a'\n[[scenario]]\nname = 'b'\n[[scenario]]\nname = 'a'",
     "scenario name 'a' appears more than once"),
])
def test_a_bad_scenario_file_is_refused_naming_the_entry(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenarios(text, "mine.toml")
    assert str(err.value).startswith("mine.toml: ") and message in str(err.value)


def test_the_fitness_is_the_weighted_mean_and_a_fall_anywhere_is_a_fall() -> None:
    scenarios = (Scenario("a", weight=3.0), Scenario("b"))
    per = np.array([[0.1, 0.2, FALL, 0.3], [0.5, FALL, 0.1, -0.1]])
    combined = combine(per, scenarios)
    assert combined[0] == pytest.approx((3 * 0.1 + 0.5) / 4)
    assert combined[1] == FALL and combined[2] == FALL
    assert combined[3] == pytest.approx((3 * 0.3 - 0.1) / 4)


def test_pushes_payloads_and_seeds_change_the_episodes() -> None:
    x = np.array([[0.3, 0.3, 0.3], [2.0, 1.0, 0.5]])
    spec = EpisodeSpec("hexapod", "tripod", 1.0, 0, (
        Scenario("flat"), Scenario("push", push=0.3, push_at=0.5), Scenario("load", payload=1.0),
        Scenario("rough-1", terrain="rough", seed=1),
        Scenario("rough-2", terrain="rough", seed=2)))
    values = [scenario_fitness(spec, i, x) for i in range(5)]
    for i in range(1, 5):
        assert not np.array_equal(values[i], values[0]), spec.scenarios[i].name
    assert not np.array_equal(values[3], values[4])
    shove = EpisodeSpec("hexapod", "tripod", 1.5, 0, (Scenario("shove", push=10.0,
                                                                push_at=0.3),))
    assert np.all(scenario_fitness(shove, 0, x) == FALL)  # 10 m/s sideways knocks it over


def test_a_row_scores_the_same_in_any_batch_split() -> None:
    # What lets an executor cut a population into work units (calibration/cluster.py).
    rng = np.random.default_rng(5)
    x = rng.random((5, 3)) * 6.0
    gains = FeedbackGains(x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy())
    whole = run_episodes("quadruped", "trot", gains, batch=5, duration=0.6, seed=2,
                         terrain="rough", payload=3.0, push=(0.3, 0.2))
    for part in (slice(0, 2), slice(2, 5), slice(4, 5)):
        alone = run_episodes("quadruped", "trot", FeedbackGains(
            x[part, 0].copy(), x[part, 1].copy(), x[part, 2].copy()),
            batch=part.stop - part.start, duration=0.6, seed=2, terrain="rough",
            payload=3.0, push=(0.3, 0.2))
        assert np.array_equal(alone.pitch, whole.pitch[part])
        assert np.array_equal(alone.x, whole.x[part])


def test_a_robust_tune_runs_every_individual_in_every_scenario() -> None:
    scenarios = parse_scenarios(GOOD)
    result = tune("hexapod", "tripod", generations=1, population=4, episode=0.6, seed=1,
                  scenarios=scenarios)
    spec = EpisodeSpec("hexapod", "tripod", 0.6, 1, scenarios)
    x = result.de.population
    expected = combine(np.stack([scenario_fitness(spec, i, x) for i in range(2)]), scenarios)
    assert np.array_equal(result.de.population_fitness, expected)


def test_gaitd_tune_scenarios_robust(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "hex.toml"
    assert main(["tune", "--robot", "hexapod", "--gait", "tripod", "--generations", "1",
                 "--population", "4", "--episode", "0.4", "--scenarios", "robust",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "1/1" in err and "episodes/s on 1 worker " in err
    assert math.isfinite(float(err.split("episodes/s")[0].split()[-1]))


@pytest.mark.parametrize(("content", "extra", "message"), [
    (None, [], "cannot read the scenario file"),
    ("[[scenario]]\nname = 'a'\nterrain = 'ice'", [], "unknown terrain 'ice'"),
    ("[[scenario]]\nname = 'a'\npush = 0.1\npush_at = 2", ["--episode", "1"],
     "push_at 2 s is not before the end of the 1 s episode"),
])
def test_gaitd_tune_refuses_a_bad_scenario_file_before_any_episode(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None,
        extra: list[str], message: str) -> None:
    scenarios = tmp_path / "s.toml"
    if content is not None:
        scenarios.write_text(content)
    before = sorted(tmp_path.iterdir())
    assert main(["tune", "--robot", "hexapod", "--gait", "tripod", "--scenarios",
                 str(scenarios), "--out", str(tmp_path / "x.toml"), *extra]) == 2
    assert message in capsys.readouterr().err
    assert sorted(tmp_path.iterdir()) == before
