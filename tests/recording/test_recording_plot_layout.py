"""``gaitd plot`` reads at a glance (issue 14): a panel per joint role and leg group, a
legend for the line styles and mode shades, no target drawn before anything is driven,
attitude in degrees, a title without nanoseconds. Drawn from a real ``gaitd sim``
recording of the hexapod (init, stand-up, walk, stop, rest, unloaded)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from matplotlib.figure import Figure
from simrun import tolerant_copy

from firmware_host.recording import plot
from firmware_host.recording.reader import Recording, read_recording

pytestmark = pytest.mark.slow  # the recording is a real `gaitd sim` run (~7 s)


class _KeptFigure(Figure):
    made: ClassVar[list[Figure]] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _KeptFigure.made.append(self)


@pytest.fixture(scope="module")
def walked(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    folder = tmp_path_factory.mktemp("plot")
    path = folder / "walk.mcap"
    done = subprocess.run([sys.executable, "-m", "firmware_host.cli", "sim", "--config",
                           str(tolerant_copy("hexapod", folder)), "--duration", "1.5",
                           "--no-network", "--record", str(path)], capture_output=True,
                          text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stdout + done.stderr  # the summary says what went wrong
    return read_recording(path)


@pytest.fixture
def drawn(walked: Recording, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Figure:
    monkeypatch.setattr(plot, "Figure", _KeptFigure)
    _KeptFigure.made.clear()
    plot.plot_recording(walked, tmp_path / "walk.png")
    (fig,) = _KeptFigure.made
    return fig


def test_one_panel_per_role_and_leg_group(drawn: Figure) -> None:
    joint_axes = drawn.axes[1:-1]
    assert len(joint_axes) == 3 * 3  # thigh, knee, ankle × front, middle, rear
    legs = [sorted(str(line.get_label()) for line in ax.lines
                   if not str(line.get_label()).startswith("_")) for ax in joint_axes]
    assert legs == [["FL", "FR"], ["ML", "MR"], ["RL", "RR"]] * 3
    assert [ax.get_title() for ax in joint_axes[:3]] == ["front legs", "middle legs", "rear legs"]
    assert [ax.get_ylabel() for ax in joint_axes[::3]] == [
        "thigh [rad]", "knee [rad]", "ankle [rad]"]


def test_the_legend_says_solid_is_target_dotted_is_measured_and_names_the_shades(
        drawn: Figure) -> None:
    (legend,) = drawn.legends
    assert [text.get_text() for text in legend.get_texts()] == [
        "target (solid)", "measured (dotted)", "stand", "walk", "rest"]
    walk_shades = [p for p in drawn.axes[0].patches if p.get_facecolor()[:3] == pytest.approx(
        (0xdf / 255, 0xf0 / 255, 0xd8 / 255))]
    assert len(walk_shades) == 1


def test_no_target_is_drawn_before_the_robot_is_driven(walked: Recording, drawn: Figure
                                                        ) -> None:
    first_driven = walked.ticks.t[list(walked.ticks.mode).index("standup")]
    for ax in drawn.axes[1:-1]:
        for line in ax.lines:
            if line.get_linestyle() == "-":
                x, y = (np.asarray(v, dtype=float) for v in line.get_data())
                assert x[np.isfinite(y)][0] >= first_driven  # no jump from the init zero


def test_attitude_is_in_degrees_and_the_title_has_no_nanoseconds(
        walked: Recording, drawn: Figure) -> None:
    att = drawn.axes[-1]
    assert att.get_ylabel() == "attitude [°]"
    yaw = next(line for line in att.lines if line.get_label() == "yaw")
    recorded = walked.ticks.attitude[:, 2]
    assert np.nanmax(np.abs(yaw.get_ydata())) == pytest.approx(
        np.degrees(np.nanmax(np.abs(recorded))))
    heading = drawn.get_suptitle()
    assert re.fullmatch(r"hexapod: walk\.mcap, \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC "
                        r"\(gaitd [\w.+-]+\)", heading), heading
