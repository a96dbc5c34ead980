"""Closed-loop episodes: every gait walks, lock-step runs repeat exactly, bad input is refused."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.episode import CONTROL_RATE_HZ, EpisodeResult, layout_of, run_episodes, twin_of
from controllers.gaits import gaits_for
from controllers.locomotion import FeedbackGains, GaitCommand, Locomotion
from sim_stub.twin.batch import TwinBatch

SLOW = pytest.mark.slow  # the quadruped is controlled at 250 Hz, the hexapod at 50: 5x the steps
GAITS = [("hexapod", "tripod"), ("hexapod", "tetrapod"), ("hexapod", "wave"),
         pytest.param("quadruped", "walk", marks=SLOW),
         pytest.param("quadruped", "trot", marks=SLOW),
         pytest.param("quadruped", "gallop", marks=SLOW)]


def _same(a: EpisodeResult, b: EpisodeResult) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f))
               for f in ("times", "pitch", "roll", "yaw", "x", "y", "forward_speed", "fell"))


@pytest.mark.parametrize(("robot", "gait"), GAITS)
def test_each_gait_walks_forward_without_falling_on_flat_ground(robot: str, gait: str) -> None:
    result = run_episodes(robot, gait, None, 1, 6.0)  # type: ignore[arg-type]
    assert not result.fell[0]
    assert result.forward_speed[0] > 0.005  # m/s: it makes headway, not just steps
    assert np.abs(result.roll).max() < 0.35 and np.abs(result.pitch).max() < 0.35
    assert abs(result.y[0, -1]) < 0.5 * result.x[0, -1] + 0.05  # roughly straight
    ticks = round(6.0 * CONTROL_RATE_HZ[robot])
    assert result.times.shape == (ticks,) and result.x.shape == result.pitch.shape == (1, ticks)


@pytest.mark.slow
def test_same_seed_same_trajectory_other_seed_other_ground() -> None:
    gains = FeedbackGains(np.array([0.2, 0.9]), np.array([0.3, 0.5]), np.array([0.1, 0.3]))
    first = run_episodes("quadruped", "trot", gains, 2, 1.0, seed=3, terrain="rough")
    again = run_episodes("quadruped", "trot", gains, 2, 1.0, seed=3, terrain="rough")
    other = run_episodes("quadruped", "trot", gains, 2, 1.0, seed=4, terrain="rough")
    assert _same(first, again)
    assert not np.array_equal(first.pitch, other.pitch)


def test_each_row_is_the_episode_it_would_be_alone() -> None:
    gains = FeedbackGains(np.array([0.2, 0.9]), np.array([0.3, 0.5]), np.array([0.1, 0.2]))
    both = run_episodes("quadruped", "walk", gains, 2, 1.5)
    alone = run_episodes("quadruped", "walk", FeedbackGains(0.9, 0.5, 0.2), 1, 1.5)
    np.testing.assert_allclose(both.x[1], alone.x[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(both.pitch[1], alone.pitch[0], rtol=0, atol=1e-9)
    assert np.abs(both.pitch[0] - both.pitch[1]).max() > 1e-3  # the gains matter


@pytest.mark.slow
def test_thread_count_does_not_change_the_result() -> None:
    layout = layout_of("hexapod")
    twin = twin_of("hexapod", layout, terrain="rough", seed=1)
    runs = []
    for threads in (1, 2):
        loco = Locomotion(layout, gaits_for(layout), batch=3, gait="tetrapod")
        sims = TwinBatch(twin, 3, threads=threads)
        sims.reset(loco.stand_pose())
        for _ in range(50):
            targets = loco.step(0.02, GaitCommand("tetrapod"), sims.attitude)
            sims.step(10, targets.position)
        runs.append((sims.position, sims.attitude, sims.time))
    assert runs[0][2] == pytest.approx(1.0)
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


@pytest.mark.slow
def test_vestibular_feedback_steadies_the_quadruped_walk() -> None:
    """RG-CPG against GD-CPG (§5.4): the shipped, DE-tuned walk-rg gains shrink the roll
    range. (Table IV's own walk gains do not, in this twin: roll 0.06 against 0.04 rad
    peak to peak without feedback; docs/twin.md.)"""
    with_feedback = run_episodes("quadruped", "walk-rg", None, 1, 6.0)
    without = run_episodes("quadruped", "walk-rg", None, 1, 6.0, feedback=False)
    assert np.ptp(with_feedback.roll) < 0.8 * np.ptp(without.roll)
    assert with_feedback.forward_speed[0] > without.forward_speed[0]


@pytest.mark.slow
def test_the_matsuoka_baseline_runs_in_the_same_episodes() -> None:
    matsuoka = run_episodes("quadruped", "trot", None, 2, 4.0, controller="matsuoka")
    gdcpg = run_episodes("quadruped", "trot", None, 2, 4.0, feedback=False)
    assert not matsuoka.fell.any() and matsuoka.forward_speed.min() > 0.01
    assert np.array_equal(matsuoka.x[0], matsuoka.x[1])  # same controller, same run
    assert not np.allclose(matsuoka.x, gdcpg.x)  # and not GD-CPG's


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"robot": "biped"}, ValueError, "unknown robot 'biped'"),
    ({"gait": "gallop"}, ValueError, "unknown gait 'gallop'"),
    ({"batch": 0}, ValueError, "batch must be a positive integer"),
    ({"duration": 0.001}, ValueError, "at least one control tick"),
    ({"terrain": "moon"}, ValueError, "unknown terrain 'moon'"),
    ({"gains": FeedbackGains(np.zeros(3), np.zeros(3), np.zeros(3))}, ValueError,
     r"expected \(2,\)"),
    ({"controller": "hopf"}, ValueError, "unknown controller 'hopf'"),
    ({"controller": "matsuoka", "gains": FeedbackGains(0.1, 0.1, 0.1)}, ValueError,
     "no feedback gains"),
])
def test_bad_requests_are_refused(kwargs: dict[str, object], error: type[Exception],
                                  match: str) -> None:
    args: dict[str, object] = {"robot": "hexapod", "gait": "tripod", "gains": None, "batch": 2,
                               "duration": 0.1}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        run_episodes(**args)  # type: ignore[arg-type]


def test_bad_batch_steps_are_refused() -> None:
    layout = layout_of("quadruped")
    sims = TwinBatch(twin_of("quadruped", layout), 2, threads=1)
    sims.reset(layout.joint_array("neutral"))
    good = np.tile(layout.joint_array("neutral"), (2, 1))
    for position, velocity, nstep in ((good[:1], None, 1), (good * np.nan, None, 1),
                                      (good, good[:, :3], 1), (good, None, 0)):
        with pytest.raises(ValueError):
            sims.step(nstep, position, velocity)
    assert sims.time == 0.0
    with pytest.raises(ValueError, match="batch must be"):
        TwinBatch(sims.twin, 0)
