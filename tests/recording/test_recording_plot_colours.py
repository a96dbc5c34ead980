"""``gaitd plot`` draws each leg in the colour ``gaitd bench paper`` gives it (issue 12)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import pytest
from conftest import Recorded
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from calibration.figure_style import leg_colour
from firmware_host.recording import plot
from firmware_host.recording.reader import read_recording


class _KeptFigure(Figure):
    made: ClassVar[list[Figure]] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _KeptFigure.made.append(self)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_plot_colours_each_leg_as_the_paper_figures_do(
        recorded: dict[str, Recorded], robot: str, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plot, "Figure", _KeptFigure)
    _KeptFigure.made.clear()
    recording = read_recording(recorded[robot].path)
    plot.plot_recording(recording, tmp_path / "run.png")
    (fig,) = _KeptFigure.made
    legs = recording.layout.leg_names
    wanted = {leg: leg_colour(leg, i) for i, leg in enumerate(legs)}
    joint_axes = fig.axes[1:-1]
    assert joint_axes
    for ax in joint_axes:
        drawn = {str(line.get_label()): line.get_color() for line in ax.lines
                 if not str(line.get_label()).startswith("_")}
        assert drawn == {leg: wanted[leg] for leg in drawn} and drawn, ax.get_ylabel()
    bars = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert [tuple(b.get_facecolor()[0]) for b in bars] == [
        pytest.approx(to_rgba(wanted[leg])) for leg in legs]
