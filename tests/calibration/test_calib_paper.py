"""Paper experiments: the measures on made-up signals, and ``gaitd bench paper --quick``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from calibration.episode import layout_of
from calibration.paper import (
    PAPER_FOOTFALLS,
    Run,
    footfalls,
    format_footfalls,
    periodic_from,
    repeat_error,
    same_cycle,
    simulate,
)
from firmware_host.cli import main


def test_periodic_from_finds_where_a_signal_starts_repeating() -> None:
    times = np.arange(0.0, 20.0, 0.01)
    period = 1.0
    wobble = np.where(times < 6.5, 0.3 * np.sin(7.3 * times), 0.0)
    signal = (np.sin(2 * math.pi * times / period) + wobble)[:, None]
    start = periodic_from(signal, times, period, start=5.0, end=20.0, tol=0.01)
    assert 5.5 <= start <= 6.5  # repeats from the moment τ + T passes the wobble's end
    assert periodic_from(np.sin(2 * math.pi * times)[:, None], times, period, start=2.0,
                         end=20.0, tol=1e-6) == pytest.approx(2.0)
    noisy = np.random.default_rng(0).normal(size=(times.size, 1))
    assert math.isnan(periodic_from(noisy, times, period, start=2.0, end=20.0, tol=0.1))


def test_repeat_error_is_each_samples_miss_one_period_later_worst_leg() -> None:
    times = np.arange(0.0, 10.0, 0.01)
    legs = np.column_stack([np.sin(2 * math.pi * times), np.cos(2 * math.pi * times)])
    legs[500, 1] += 0.2  # one leg glitches once, at t = 5 s
    err = repeat_error(legs, times, 1.0, start=2.0, end=8.0)
    assert err.size == 600 - 100  # τ from 2 s to 7 s: τ + T still before the end
    worst = {round(2.0 + 0.01 * i, 2) for i in np.flatnonzero(err > 1e-9)}
    assert worst == {4.0, 5.0} and err.max() == pytest.approx(0.2)  # 5 s seen from 4 s and 5 s
    assert repeat_error(legs, times, 1.0, start=2.0, end=2.5).size == 0  # shorter than T


def _run_with_support(lags: dict[str, float], period: float) -> Run:
    layout = layout_of("quadruped")
    times = np.arange(1, 801) * 0.01
    phase = np.array([2 * math.pi * (times / period) - lags[leg]
                      for leg in layout.leg_names]).T
    support = (np.cos(phase) > 0.0)[None]
    zeros = np.zeros((1, times.size))
    legs = np.zeros((1, times.size, 4))
    return Run("quadruped", layout, times, ("trot",) * times.size, zeros, zeros, zeros, zeros,
               zeros, legs, legs, support, np.zeros((1, times.size), dtype=bool))


def test_footfalls_group_and_order_the_legs() -> None:
    pi = math.pi
    walk = _run_with_support({"FL": 0.0, "RR": pi / 2, "FR": pi, "RL": 3 * pi / 2}, 2.0)
    groups = footfalls(walk, 2.0)
    assert format_footfalls(groups, ("FL", "FR", "RL", "RR")) == "FL – RR – FR – RL"
    assert same_cycle(groups, PAPER_FOOTFALLS["walk"])
    assert not same_cycle(groups, "FL – FR – RR – RL")
    trot = _run_with_support({"FL": 0.0, "RR": 0.0, "FR": pi, "RL": pi}, 2.0)
    groups = footfalls(trot, 2.0)
    assert same_cycle(groups, PAPER_FOOTFALLS["trot"])
    assert not same_cycle(groups, PAPER_FOOTFALLS["gallop"])


def test_a_short_run_records_every_tick_and_a_bad_schedule_is_refused() -> None:
    run = simulate("hexapod", [("tripod", 0.4), ("wave", 0.2)], feedback=False)
    assert run.times.shape == (30,) and run.gait[19] == "tripod" and run.gait[20] == "wave"
    assert run.thigh.shape == run.thigh_target.shape == run.support.shape == (1, 30, 6)
    assert not run.fell[0] and math.isnan(run.fell_at(0))
    with pytest.raises(ValueError, match="at least one"):
        simulate("hexapod", [])
    with pytest.raises(ValueError, match="at least one tick"):
        simulate("hexapod", [("tripod", 0.001)])
    with pytest.raises(ValueError, match=r"duty 0\.833"):
        simulate("hexapod", [("wave", 0.1)], controller="matsuoka")


@pytest.mark.slow
def test_gaitd_bench_paper_quick_writes_the_report_and_prints_its_tables(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    assert main(["bench", "paper", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    report = (out / "report.md").read_text(encoding="utf-8")
    for title in ("## Gaits (Fig. 12, 15)", "## Walk → trot → gallop (Fig. 13)",
                  "## Slope device (Fig. 17, 19)", "## Matsuoka vs GD vs RG (Fig. 20–24)",
                  "## Twin vs paper"):
        assert title in report and title in printed
    figures = ["fig12_quadruped_gaits.png", "fig13_transition.png", "fig15_hexapod_gaits.png",
               "fig19_slope.png", "fig20_21_pitch_roll.png", "fig22_yaw.png",
               "fig23_speed.png", "fig24_fitness.png"]
    for name in figures:
        assert (out / name).stat().st_size > 5000
        assert f"![{name}]({name})" in report
    rows = [line for line in report.splitlines() if line.startswith("| quadruped | walk |")]
    assert rows and rows[0].count("|") == 10
    assert "| walk | RG-CPG |" in report and "| gallop | Matsuoka-CPG |" in report


def test_gaitd_bench_paper_reports_an_unwritable_directory(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["bench", "paper", "--quick", "--out", str(blocker / "sub")]) == 1
    assert "cannot write to" in capsys.readouterr().err
