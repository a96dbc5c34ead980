"""The report's figures: readable axes, legends off the curves, falls drawn as falls, and the
leg colours of ``gaitd plot`` (issue 12, "Report")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from calibration import paper_figures
from calibration.episode import layout_of
from calibration.figure_style import (
    FALL_MARKER,
    LEG_COLOURS,
    MIN_ANGLE_SPAN,
    MIN_SPEED_SPAN,
    leg_colour,
    until,
)
from calibration.paper import CONTROLLERS, Run

RATE = 100.0


def _run(robot: str = "quadruped", *, seconds: float = 5.0, fell_at: float | None = None,
         rows: int = 1, roll_scale: float = 0.1, gait: str = "walk") -> Run:
    """A made-up run: the trunk sways and walks forward at 0.1 m/s; if it falls at
    ``fell_at`` [s] it lies still from then on: flat lines, if drawn."""
    layout = layout_of(robot)
    times = np.arange(1, round(seconds * RATE) + 1) / RATE
    legs = len(layout.leg_names)
    sway = np.sin(2 * math.pi * times)
    pitch = np.tile(0.05 * sway, (rows, 1))
    roll = np.tile(roll_scale * np.cos(2 * math.pi * times), (rows, 1))
    yaw = np.tile(0.02 * sway, (rows, 1))
    x = np.tile(0.1 * times, (rows, 1))
    fallen = np.zeros((rows, times.size), dtype=bool)
    if fell_at is not None:
        down = times >= fell_at
        fallen[:, down] = True
        pitch[:, down] = pitch[:, down][:, :1]
        roll[:, down] = roll[:, down][:, :1]
        yaw[:, down] = yaw[:, down][:, :1]
        x[:, down] = x[:, down][:, :1]
    phase = 2 * math.pi * times[None, :, None] - np.arange(legs) * math.pi / 2
    thigh = np.broadcast_to(0.2 * np.sin(phase), (rows, times.size, legs)).copy()
    support = np.cos(phase) > 0.0
    support = np.broadcast_to(support, (rows, times.size, legs)).copy()
    return Run(robot, layout, times, (gait,) * times.size, roll, pitch, yaw, x,
               np.zeros_like(x), thigh, thigh.copy(), support, fallen)  # type: ignore[arg-type]


def _comparison(fallen_controller: int | None = 2) -> dict[str, list[Run]]:
    """Walk and gallop under the three controllers; in gallop one of them falls at 2 s and
    roll stays at numerical noise (a left-right symmetric gait)."""
    walk = [_run() for _ in CONTROLLERS]
    gallop = [_run(roll_scale=1e-15, gait="gallop",
                   fell_at=2.0 if k == fallen_controller else None)
              for k in range(len(CONTROLLERS))]
    return {"walk": walk, "gallop": gallop}


def _drawn(fig: Figure) -> Figure:
    fig.canvas.draw()
    return fig


def _data_axes(fig: Figure) -> list[Axes]:
    return [ax for ax in fig.axes if ax.lines or ax.patches]


def _overlap(a: object, b: object) -> float:
    """Area [px²] two display-space bounding boxes share."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)  # type: ignore[attr-defined]
    h = min(a.y1, b.y1) - max(a.y0, b.y0)  # type: ignore[attr-defined]
    return max(0.0, w) * max(0.0, h)


def _all_figures() -> dict[str, Figure]:
    comparison = _comparison()
    transition = {"GD-CPG": _run(seconds=6.0), "RG-CPG": _run(seconds=6.0, fell_at=4.5)}
    trot = _run(rows=2, fell_at=3.0)
    trot.fallen[1] = False  # RG-CPG (row 0) falls, GD-CPG walks on
    slope = {"trot-slope": trot, "gallop-slope": _run(rows=2)}
    quad = {g: _run(gait=g) for g in ("walk", "trot", "gallop")}
    return {
        "gaits": paper_figures.gait_diagrams(quad, list(quad)),
        "transition": paper_figures.transition(transition, [2.0, 4.0]),
        "slope": paper_figures.slope(slope),
        "attitude": paper_figures.attitude(comparison),
        "yaw": paper_figures.yaw(comparison),
        "speed": paper_figures.speed(comparison),
        "fitness": paper_figures.fitness_bars({"walk": [0.01, 0.02, 0.03],
                                               "gallop": [0.01, -math.inf, 0.02]}),
    }


@pytest.fixture(scope="module")
def figures() -> dict[str, Figure]:
    return {name: _drawn(fig) for name, fig in _all_figures().items()}


@pytest.mark.parametrize("name", ["gaits", "transition", "slope", "attitude", "yaw", "speed",
                                  "fitness"])
def test_no_legend_covers_a_plot(figures: dict[str, Figure], name: str) -> None:
    fig = figures[name]
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += fig.legends
    assert legends, "the figure has no legend"
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in _data_axes(fig):
            assert _overlap(box, ax.get_window_extent(renderer)) == 0.0, ax.get_ylabel()


@pytest.mark.parametrize(("name", "span"), [("attitude", MIN_ANGLE_SPAN),
                                            ("yaw", MIN_ANGLE_SPAN), ("speed", MIN_SPEED_SPAN),
                                            ("transition", MIN_ANGLE_SPAN),
                                            ("slope", MIN_ANGLE_SPAN)])
def test_no_axis_blows_numerical_noise_up_to_full_height(
        figures: dict[str, Figure], name: str, span: float) -> None:
    for ax in _data_axes(figures[name]):
        low, high = ax.get_ylim()
        assert high - low >= span * (1 - 1e-9), ax.get_ylabel()
        assert ax.yaxis.get_offset_text().get_text() == "", ax.get_ylabel()  # no "1e-15"


def _fall_markers(ax: Axes) -> list[Line2D]:
    return [line for line in ax.lines if line.get_marker() == FALL_MARKER]


@pytest.mark.parametrize(("name", "fell_at"), [("attitude", 2.0), ("yaw", 2.0), ("speed", 2.0),
                                               ("transition", 4.5)])
def test_a_fallen_robots_curve_stops_where_it_fell_with_a_marker(
        figures: dict[str, Figure], name: str, fell_at: float) -> None:
    fig = figures[name]
    marked = [ax for ax in _data_axes(fig) if _fall_markers(ax)]
    assert marked, "no fall marker"
    for ax in marked:
        (marker,) = _fall_markers(ax)
        assert marker.get_xdata()[0] == pytest.approx(fell_at, abs=1.5 / RATE)
        fell_line = next(line for line in ax.lines if line.get_color() == marker.get_color()
                         and line is not marker)
        assert max(fell_line.get_xdata()) <= fell_at + 1.5 / RATE  # nothing after the fall
        assert "fell" in str(fell_line.get_label())
        others = [line for line in ax.lines if line.get_color() != marker.get_color()
                  and len(line.get_xdata()) > 2]  # curves, not vertical rules
        assert others and all(max(line.get_xdata()) > fell_at + 1.0 for line in others)


def test_the_slope_curve_of_a_fallen_robot_stops_at_its_fall(figures: dict[str, Figure]) -> None:
    top = _data_axes(figures["slope"])[0]
    (marker,) = _fall_markers(top)
    assert marker.get_xdata()[0] == pytest.approx(0.1 * 3.0, abs=0.002)  # trunk x at 3 s
    assert not _fall_markers(_data_axes(figures["slope"])[1])


def test_a_fall_without_a_score_is_labelled_on_the_fitness_chart(
        figures: dict[str, Figure]) -> None:
    (ax,) = _data_axes(figures["fitness"])
    assert [t.get_text() for t in ax.texts] == ["fell"]
    assert len(ax.patches) == 5  # one bar per finite score


def test_until_cuts_after_the_fall_tick_and_keeps_everything_otherwise() -> None:
    times = np.arange(1, 11) * 0.1
    assert until(times, math.nan) == 10
    assert until(times, 0.5) == 5  # samples 0.1 … 0.5
    assert until(times, 0.1) == 1


def test_the_gait_diagrams_draw_each_leg_in_its_gaitd_plot_colour(
        figures: dict[str, Figure]) -> None:
    fig = figures["gaits"]
    thigh_ax = fig.axes[0]
    legs = layout_of("quadruped").leg_names
    assert [line.get_color() for line in thigh_ax.lines] == [LEG_COLOURS[leg] for leg in legs]
    handles = fig.legends[0].legend_handles
    assert [h.get_color() for h in handles] == [LEG_COLOURS[leg] for leg in legs]  # type: ignore[union-attr]
    hexapod = layout_of("hexapod").leg_names
    assert len({leg_colour(leg, i) for i, leg in enumerate(hexapod)}) == 6
    assert leg_colour("LF", 0) not in LEG_COLOURS.values()  # another robot's legs: distinct
