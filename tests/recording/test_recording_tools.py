"""``gaitd log info`` figures and ``gaitd plot`` on real recordings (issue 7)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import RATE_HZ, TICKS, Recorded
from matplotlib import image
from recording_driver import SyntheticLoop

from firmware_host.cli import main
from firmware_host.recording.info import summarize
from firmware_host.recording.plot import joint_groups, support_intervals
from firmware_host.recording.reader import read_recording
from firmware_host.recording.recorder import Recorder

OVERRUN_TICKS = len([k for k in range(TICKS) if k % 97 == 96])


def test_info_figures_match_what_the_loop_did(recorded: dict[str, Recorded]) -> None:
    info = summarize(read_recording(recorded["hexapod"].path))
    assert info.ticks == TICKS and info.rate_hz == pytest.approx(RATE_HZ)
    assert info.duration_s == pytest.approx((TICKS - 1) / RATE_HZ)
    assert (info.gaps, info.missing_ticks) == (0, 0)
    assert info.overruns == OVERRUN_TICKS
    assert len(info.faults) == 1 and "FL_knee over temperature" in info.faults[0]
    assert info.faults[0].startswith("t=0.200 s gaitd.safety")
    assert (info.commands, info.commands_refused, info.verbs) == (2, 1, {"walk": 1, "gait": 1})
    assert info.mode_seconds["standup"] == pytest.approx(20 / RATE_HZ)
    assert info.gaits == ("tripod",)
    assert info.channels == {"/command": 2, "/log": 3, "/status": 12,
                             "/tf": recorded["hexapod"].loop.frame_count(TICKS), "/tick": TICKS}
    assert 30 <= info.lateness_p50_us <= 50 and info.lateness_max_us <= 50


def test_gaps_count_the_missing_ticks(start_recorder: Callable[..., Recorder],
                                      tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "gaps.mcap")
    loop = SyntheticLoop(rec._codec.layout, "tripod", RATE_HZ)
    loop.run(rec, 30)
    loop.run(rec, 25, start=35)  # 30..34 never reached the file
    loop.run(rec, 10, start=61)  # 60 neither
    rec.close()
    info = summarize(read_recording(tmp_path / "gaps.mcap"))
    assert (info.ticks, info.gaps, info.missing_ticks) == (65, 2, 6)


def test_log_info_prints_the_figures(recorded: dict[str, Recorded],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = str(recorded["quadruped"].path)
    assert main(["log", "info", path]) == 0
    text = capsys.readouterr().out
    assert f"ticks         {TICKS} at 500.0 Hz" in text
    assert f"overruns      {OVERRUN_TICKS} (dt > 1.5 periods)" in text
    assert "commands      2, refused 1 (gait 1, walk 1)" in text
    assert "faults        1 (warnings 0)" in text and "/tick 600" in text
    assert main(["log", "info", "--json", path]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["ticks"] == TICKS and figures["robot_id"] == "quadruped"


def test_log_info_on_a_torn_file_points_to_recover(recorded: dict[str, Recorded],
                                                   tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    data = recorded["quadruped"].path.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: len(data) // 2])
    assert main(["log", "info", str(torn)]) == 1
    assert f"gaitd log recover {torn}" in capsys.readouterr().err


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_plot_draws_a_non_empty_picture(recorded: dict[str, Recorded], robot: str,
                                        tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    out = tmp_path / f"{robot}.png"
    assert main(["plot", str(recorded[robot].path), "-o", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 30_000
    pixels = image.imread(out)
    assert pixels.shape[0] > 800 and pixels.std() > 0.05  # drawn, not blank
    coloured = np.abs(pixels[..., 0] - pixels[..., 2]) > 0.3  # the support bars and curves
    assert coloured.mean() > 0.01


def test_plot_draws_a_window_and_refuses_an_empty_one(recorded: dict[str, Recorded],
                                                      tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    path = str(recorded["hexapod"].path)
    out = tmp_path / "window.png"
    assert main(["plot", path, "-o", str(out), "--start", "0.2", "--end", "0.6"]) == 0
    assert out.stat().st_size > 20_000
    capsys.readouterr()
    assert main(["plot", path, "-o", str(tmp_path / "none.png"), "--start", "50"]) == 1
    assert "no tick between 50.0 and None s" in capsys.readouterr().err
    assert not (tmp_path / "none.png").exists()
    assert main(["plot", path, "-o", str(tmp_path / "missing-dir" / "x.png")]) == 1
    assert "cannot write" in capsys.readouterr().err


def test_support_intervals_are_the_runs_of_support() -> None:
    t = np.arange(6, dtype=float)
    support = np.array([True, True, False, False, True, False])
    assert support_intervals(t, support) == [(0.0, 2.0), (4.0, 1.0)]
    assert support_intervals(t, np.ones(6, dtype=bool)) == [(0.0, 6.0)]
    assert support_intervals(t, np.zeros(6, dtype=bool)) == []
    assert support_intervals(t[:0], support[:0]) == []


def test_joints_are_grouped_by_role_from_the_description(recorded: dict[str, Recorded]) -> None:
    hexapod = read_recording(recorded["hexapod"].path)
    groups = joint_groups(hexapod)
    assert list(groups) == ["thigh", "knee", "ankle"]
    names = hexapod.layout.joint_names
    assert [names[j] for j, _leg in groups["knee"]] == [f"{leg}_knee" for leg in
                                                        hexapod.layout.leg_names]
    quadruped = read_recording(recorded["quadruped"].path)
    assert list(joint_groups(quadruped)) == ["hip", "thigh", "knee"]


def test_without_a_description_joints_are_taken_leg_by_leg(recorded: dict[str, Recorded]
                                                           ) -> None:
    bare = dataclasses.replace(read_recording(recorded["hexapod"].path), description_toml=None)
    groups = joint_groups(bare)
    assert list(groups) == [f"joint {k} of each leg" for k in (1, 2, 3)]
    assert groups["joint 2 of each leg"] == [(3 * leg + 1, leg) for leg in range(6)]


def test_a_recording_without_ticks_has_figures_but_no_plot(
        start_recorder: Callable[..., Recorder], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "empty.mcap"
    start_recorder(path).close()
    assert main(["log", "info", str(path)]) == 0
    assert "ticks         0 at 0.0 Hz" in capsys.readouterr().out
    assert main(["plot", str(path), "-o", str(tmp_path / "empty.png")]) == 1
    assert "no tick" in capsys.readouterr().err
