"""Yaw drift and heading step: the measures on made-up runs, the issue's targets in the
twin with the shipped gains, and ``gaitd bench heading --quick``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.heading import (
    REACH_LIMIT,
    STEP_HEADING,
    HeadingRun,
    drift_of,
    simulate_heading,
    step_of,
)
from firmware_host.cli import main
from firmware_host.verbs.bench_heading import shipped_gains


def _run(yaw: np.ndarray, heading: float = STEP_HEADING, command_at: float = 5.0,
         period: float = 1.0, dt: float = 0.02) -> HeadingRun:
    times = np.arange(1, yaw.size + 1) * dt
    x = np.linspace(0.0, 1.0, yaw.size)[None]
    return HeadingRun("hexapod", "tripod", times, yaw[None], x, np.zeros_like(x),
                      np.zeros(1, dtype=bool), heading, command_at, period)


def test_reach_is_when_the_yaw_stays_within_the_tolerance_for_good() -> None:
    t = np.arange(1, 1001) * 0.02  # 20 s
    yaw = np.where(t < 5.0, 0.0, 0.5 * (1.0 - np.exp(-(t - 5.0) / 2.0)))
    yaw[(t > 9.0) & (t < 9.5)] = 0.2  # a lapse after it first came within 0.1 rad
    step = step_of(_run(yaw))
    # 0.5·e^{-τ/2} < 0.1 from τ = 2·ln 5 = 3.22 s, but the lapse ends at 9.5 s.
    assert step.reach == pytest.approx(9.5 - 5.0, abs=0.03)
    assert step.final_error == pytest.approx(-0.5 * math.exp(-7.25), abs=1e-3)
    assert step.ok and not step.fell


def test_a_yaw_that_never_settles_has_no_reach_time() -> None:
    t = np.arange(1, 1001) * 0.02
    step = step_of(_run(np.where(t < 5.0, 0.0, 0.3)))
    assert math.isnan(step.reach) and not step.ok
    assert step.final_error == pytest.approx(-0.2)


def test_the_error_is_wrapped_across_pi() -> None:
    """Heading 3.1 rad, yaw −3.1 rad from the command on: 0.08 rad apart the short way,
    so reached at once (not 6.2 rad away)."""
    t = np.arange(1, 501) * 0.02
    step = step_of(_run(np.where(t <= 1.0, 0.0, -3.1), heading=3.1, command_at=1.0))
    assert step.reach == 0.0
    assert step.final_error == pytest.approx(2.0 * math.pi - 6.2)


def test_drift_is_the_last_cycles_mean_and_the_peak_after_the_first() -> None:
    t = np.arange(1, 1501) * 0.02  # 30 s
    yaw = 0.002 * t + 0.03 * np.sin(2.0 * math.pi * t)  # 1 s cycle wobble
    yaw[t < 0.5] = 0.5  # start-up, before the first cycle: not counted
    drift = drift_of(_run(yaw, heading=0.0, command_at=0.0))
    assert drift.final == pytest.approx(0.002 * 29.5, abs=1e-3)
    assert drift.peak == pytest.approx(0.06 + 0.03, abs=2e-3)
    assert drift.ok
    assert not drift_of(_run(yaw + 0.05, heading=0.0, command_at=0.0)).ok


def test_simulate_heading_refuses_what_it_cannot_run() -> None:
    with pytest.raises(ValueError, match="unknown gait 'trot' for the hexapod"):
        simulate_heading("hexapod", "trot", None, seconds=1.0)
    with pytest.raises(ValueError, match="0 ≤ command_at ≤ seconds"):
        simulate_heading("hexapod", "tripod", None, seconds=1.0, command_at=2.0)


@pytest.mark.slow
@pytest.mark.parametrize("gait", ["tripod", "tetrapod", "wave"])
def test_the_hexapod_reaches_a_commanded_heading_within_10_s(gait: str) -> None:
    """Issue 12 with the shipped hexapod gains: heading 0.5 rad, commanded after 5 s of
    walking, is within 0.1 rad in 10 s and stays so for 5 s more."""
    run = simulate_heading("hexapod", gait, shipped_gains("hexapod")[gait], seconds=20.0,
                           heading=STEP_HEADING, command_at=5.0)
    step = step_of(run)
    assert not step.fell
    assert step.reach <= REACH_LIMIT


@pytest.mark.slow
@pytest.mark.timeout(600)  # nine short twin runs; 15 s on an idle 2-core machine
def test_gaitd_bench_heading_quick_prints_its_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "heading", "--quick"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| hexapod |")
            or line.startswith("| quadruped |")]
    assert [r.split("|")[2].strip() for r in rows] == ["tripod", "tetrapod", "wave",
                                                       "walk", "trot", "gallop"]
    assert all(r.count("|") == 11 for r in rows)
    assert "--quick: short runs" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["--ky", "1,x"], "--ky must be comma-separated numbers"),
    (["--ky", "nan"], "--ky must be finite numbers"),
    (["--robot", "hexapod", "--gait", "trot"], "unknown gait 'trot' for hexapod"),
])
def test_gaitd_bench_heading_refuses_bad_arguments_and_runs_nothing(
        argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "heading", *argv]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and captured.out == ""
