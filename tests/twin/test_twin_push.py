"""Beyond the paper: pushes on the twin's trunk, ±2 cm rough ground, ``gaitd bench push``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.episode import layout_of, twin_of
from calibration.push_rough import (
    RELIEF,
    PushTrial,
    largest_survived,
    push_gait,
)
from controllers.gaits import gaits_for
from controllers.locomotion import Locomotion
from firmware_host.cli import main
from sim_stub.twin.batch import TwinBatch
from sim_stub.twin.plant import TwinPlant


def _standing(rows: int) -> tuple[TwinBatch, np.ndarray]:
    layout = layout_of("quadruped")
    sims = TwinBatch(twin_of("quadruped", layout), rows, threads=1)
    stand = Locomotion(layout, gaits_for(layout), batch=rows, gait="trot").stand_pose()
    sims.reset(stand)
    return sims, np.tile(stand, (rows, 1))


def test_a_push_hands_the_whole_robot_the_velocity_change() -> None:
    sims, pose = _standing(2)
    sims.step(50, pose)  # settle
    before = sims.position
    sims.push(np.array([[0.0, 0.0, 0.0], [0.0, 0.4, 0.0]]))
    sims.step(5, pose)  # 10 ms: the robot slides with its new velocity
    moved = sims.position - before
    assert abs(moved[0, 1]) < 1e-4
    assert moved[1, 1] == pytest.approx(0.4 * 0.010, rel=0.25)


def test_a_push_of_the_wrong_shape_or_not_finite_is_refused_and_changes_nothing() -> None:
    sims, pose = _standing(2)
    untouched, _ = _standing(2)
    sims.step(10, pose)
    untouched.step(10, pose)
    for bad in (np.zeros(3), np.zeros((2, 2)), np.array([[0.0, math.nan, 0.0]] * 2)):
        with pytest.raises(ValueError, match="finite velocity change of shape"):
            sims.push(bad)
    sims.step(20, pose)
    untouched.step(20, pose)
    np.testing.assert_array_equal(sims.position, untouched.position)  # deterministic twins


def test_the_rough_ground_spans_the_relief_asked_for() -> None:
    twin = twin_of("quadruped", layout_of("quadruped"), "rough", 3, relief=RELIEF)
    heights = twin.ground.heights
    assert heights is not None
    assert float(heights.max() - heights.min()) == pytest.approx(RELIEF)
    default = twin_of("quadruped", layout_of("quadruped"), "rough", 3).ground.heights
    assert default is not None and float(np.ptp(default)) > 1.4 * RELIEF  # not the default


def test_largest_survived_stops_at_the_first_fall() -> None:
    pushes = (0.2, 0.4, 0.6, 0.8)
    assert largest_survived(pushes, (False, False, True, False)) == 0.4
    assert largest_survived(pushes, (False,) * 4) == 0.8
    assert largest_survived(pushes, (True, False, False, False)) == 0.0


def test_a_hard_push_topples_the_robot_and_a_gentle_one_does_not() -> None:
    result = push_gait("trot", PushTrial(pushes=(0.2, 2.5), warmup=1.0, observe=1.5))
    assert result.pushes == (0.0, 0.2, 2.5)
    assert result.fell == (False, False, True)
    assert math.isnan(result.fell_at[1]) and 1.0 < result.fell_at[2] <= 2.5
    assert result.sideways[2] > result.sideways[1] > result.sideways[0] - 0.02  # to the left
    assert result.mass == pytest.approx(50.0)


@pytest.mark.parametrize(("trial", "message"), [
    (PushTrial(pushes=(), warmup=1.0, observe=1.0), "ascending and not empty"),
    (PushTrial(pushes=(0.5, 0.2), warmup=1.0, observe=1.0), "ascending"),
    (PushTrial(pushes=(0.0, 0.2), warmup=1.0, observe=1.0), "must be positive"),
    (PushTrial(pushes=(0.2,), warmup=0.0, observe=1.0), "must be positive"),
])
def test_a_bad_trial_is_refused(trial: PushTrial, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        push_gait("walk", trial)


def test_an_unknown_gait_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown gait 'tripod'"):
        push_gait("tripod", PushTrial(pushes=(0.2,), warmup=1.0, observe=1.0))


@pytest.mark.slow
def test_gaitd_bench_push_quick_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "push", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "rough ground (relief 4 cm, ±2 cm" in out
    lines = out.strip().splitlines()
    assert lines[1].split()[:3] == ["gait", "rough", "alone"]
    for gait, line in zip(("walk", "trot", "gallop"), lines[2:], strict=True):
        cells = line.split()
        assert cells[0] == gait and cells[1] in ("stands", "fell")
        assert sum(cell.endswith(("✓", "✗")) for cell in cells) == 3  # 0.25, 0.5, 1 m/s


def test_the_service_plant_takes_a_push_and_refuses_a_bad_one() -> None:
    layout = layout_of("quadruped")
    plant = TwinPlant(twin_of("quadruped", layout))
    pose = Locomotion(layout, gaits_for(layout), batch=1, gait="trot").stand_pose()
    plant.step(0.2, pose)
    y = plant.state.y
    with pytest.raises(ValueError, match=r"finite \(vx, vy, vz\)"):
        plant.push((0.0, math.inf, 0.0))
    plant.push((0.0, 0.5, 0.0))
    plant.step(0.01, pose)
    assert plant.state.y - y == pytest.approx(0.5 * 0.01, rel=0.3)
