"""Tuning in the twin: a short DE run improves on its initial population; ``gaitd tune``
writes a description that loads, its history and its plot; bad requests change nothing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from calibration.episode import DescribedRobot, Robot, run_episodes
from calibration.tuning import BOUNDS, gains_objective, history_csv, tune
from controllers.feedback import FeedbackGains
from firmware_host.cli import main
from firmware_host.description.load import parse_description, shipped_description_path
from firmware_host.verbs.tune import described_robot, with_feedback


def test_a_short_run_improves_on_its_initial_population() -> None:
    result = tune("hexapod", "tripod", generations=3, population=6, episode=1.5, seed=2)
    first, last = result.history[0], result.history[-1]
    assert len(result.history) == 4 and result.de.evaluations == 24
    assert last.mean > first.mean and last.best >= first.best
    assert (result.kp, result.kr, result.ky) == last.best_x
    assert all(lo <= v <= hi for v, (lo, hi) in zip(last.best_x, BOUNDS, strict=True))
    assert result.fitness == last.best and math.isfinite(result.fitness)


def test_the_objective_is_deterministic_and_tells_gains_apart() -> None:
    objective = gains_objective("hexapod", "tripod", episode=1.0, seed=0)
    x = np.array([[0.0, 0.0, 0.0], [1.5, 1.5, 1.5], [0.0, 0.0, 0.0]])
    one, two = objective(x), objective(x)
    assert np.array_equal(one, two)
    assert one[0] == one[2] != one[1]


def test_feedback_table_is_replaced_or_added_and_the_copy_loads() -> None:
    text = shipped_description_path("quadruped").read_text(encoding="utf-8")
    once = with_feedback(text, "walk", 0.1, 0.2, 0.3)
    twice = with_feedback(once + "\n[feedback.trot]\nkp = 1.0\nkr = 0.0\nky = 0.0\n",
                          "walk", 0.5, 0.6, 0.7)
    gains = dict(parse_description(twice).feedback)
    assert (gains["walk"].kp, gains["walk"].kr, gains["walk"].ky) == (0.5, 0.6, 0.7)
    assert gains["trot"].kp == 1.0
    assert twice.count("[feedback.walk]") == 1
    assert twice.startswith(text.rstrip("\n").split("\n")[0])


def test_history_csv_has_a_row_per_generation() -> None:
    result = tune("hexapod", "tripod", generations=1, population=4, episode=0.5)
    rows = history_csv(result.history).splitlines()
    assert rows[0].startswith("generation,evaluations,best,mean")
    assert len(rows) == 3 and rows[2].startswith("1,8,")


def test_gaitd_tune_writes_a_loadable_description_history_and_plot(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "hex.toml"
    code = main(["tune", "--robot", "hexapod", "--gait", "tetrapod", "--generations", "2",
                 "--population", "4", "--episode", "1", "--seed", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "tune hexapod/tetrapod [" in captured.err and "2/2" in captured.err
    assert "hexapod tetrapod: kp = " in captured.out
    assert out.with_suffix(".history.png").stat().st_size > 1000
    assert len(out.with_suffix(".history.csv").read_text().splitlines()) == 4
    assert main(["check-config", str(out)]) == 0
    assert "[feedback.tetrapod]" in out.read_text()


@pytest.mark.parametrize(("argv", "message"), [
    (["--gait", "gallop"], "unknown gait 'gallop' for the hexapod; known: tripod"),
    (["--gait", "tripod", "--population", "3"], "--population must be ≥ 4"),
    (["--gait", "tripod", "--generations", "-1"], "--generations must be ≥ 0"),
    (["--gait", "tripod", "--episode", "0"], "--episode must be a positive number"),
    (["--gait", "tripod", "--episode", "nan"], "--episode must be a positive number"),
])
def test_bad_requests_fail_before_any_episode(argv: list[str], message: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.toml"
    assert main(["tune", "--robot", "hexapod", "--out", str(out), *argv]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_missing_output_directory_is_refused(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "nowhere" / "x.toml"
    assert main(["tune", "--robot", "hexapod", "--gait", "tripod", "--out", str(out)]) == 2
    assert "no directory" in capsys.readouterr().err



def _described(robot: str, old: str = "", new: str = "") -> DescribedRobot:
    text = shipped_description_path(robot).read_text()
    assert old in text
    return described_robot(parse_description(text.replace(old, new, 1), f"{robot}.toml"))


@pytest.mark.parametrize(("robot", "gait", "mass"), [
    ("hexapod", "tripod", "mass = 2.37"), ("quadruped", "trot", "mass = 50.0")])
def test_a_described_robot_runs_the_episodes_of_its_description(
        robot: Robot, gait: str, mass: str) -> None:
    # Gains given: the shipped episodes take the hexapod's presets without the file's
    # [feedback] tables (calibration.episode.SHIPPED_FEEDBACK), a described robot with them.
    gains = FeedbackGains(np.array([0.3]), np.array([0.3]), np.array([2.0]))
    shipped = run_episodes(robot, gait, gains, batch=1, duration=1.0)
    same = run_episodes(_described(robot), gait, gains, batch=1, duration=1.0)
    assert np.array_equal(same.x, shipped.x) and np.array_equal(same.pitch, shipped.pitch)
    heavier = run_episodes(_described(robot, mass, "mass = 90.0"), gait, gains, batch=1,
                           duration=1.0)
    assert not np.array_equal(heavier.pitch, shipped.pitch)  # the file's body, not the shipped


def test_gaitd_tune_config_tunes_any_described_robot_into_a_copy_of_its_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mine = tmp_path / "mine.toml"
    mine.write_text(shipped_description_path("hexapod").read_text().replace(
        'id = "hexapod"', 'id = "mine"', 1))
    out = tmp_path / "mine-tuned.toml"
    assert main(["tune", "--config", str(mine), "--gait", "wave", "--generations", "1",
                 "--population", "4", "--episode", "0.5", "--out", str(out)]) == 0
    assert "mine wave: kp = " in capsys.readouterr().out
    tuned = parse_description(out.read_text(), str(out))
    assert tuned.robot_id == "mine" and "wave" in dict(tuned.feedback)
    assert main(["tune", "--config", str(mine), "--gait", "wav"]) == 2
    assert "unknown gait 'wav' for the mine; known: tripod, tetrapod, wave; did you mean " \
           "'wave'?" in capsys.readouterr().err
