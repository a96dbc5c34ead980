"""Figures of the paper experiments (Fig. 12, 13, 15, 19–24) from :mod:`calibration.paper`
runs, drawn on matplotlib's Agg canvas (no pyplot, no global backend switch).

Each function returns a :class:`~matplotlib.figure.Figure`; :func:`save` writes it. They
follow :mod:`calibration.figure_style`: legs in the colours ``gaitd plot`` uses, legends
beside the axes, angle and speed axes never narrower than a readable span, and the curves
of a robot that fell stopping where it fell, with a marker.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from calibration.figure_style import (
    MIN_ANGLE_SPAN,
    MIN_SPEED_SPAN,
    at_least,
    curve,
    leg_colours,
    legend_outside,
    until,
)
from calibration.paper import CONTROLLERS, Run, period_of, slope_device_x

CONTROLLER_COLOURS = dict(zip(CONTROLLERS, ("tab:gray", "tab:purple", "tab:cyan"),
                              strict=True))
SLOPE_COLOURS = {"RG-CPG": "tab:cyan", "GD-CPG": "tab:purple"}  # as in the comparison


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG to ``path``."""
    fig.savefig(path)
    return path


def _gait_panel(thigh_ax: Axes, foot_ax: Axes, run: Run, gait: str) -> None:
    """Thigh angles and footfall bars over the last two cycles (Fig. 12 / 15 style)."""
    period = period_of(run.robot, gait)
    keep = run.times > run.times[-1] - 2.0 * period
    t = run.times[keep]
    colours = leg_colours(run.layout.leg_names)
    for i, leg in enumerate(run.layout.leg_names):
        thigh_ax.plot(t, run.thigh[0, keep, i], color=colours[i], label=leg, lw=1.2)
        support = run.support[0, keep, i]
        foot_ax.plot(t, np.where(support, -i, np.nan), color=colours[i], lw=5,
                     solid_capstyle="butt")
        foot_ax.plot(t, np.where(support, np.nan, -i), color="black", lw=0.7, ls="--")
    fell = run.fell_at(0)
    title = f"{run.robot} {gait}" + (f" (fell at {fell:.1f} s)" if np.isfinite(fell) else "")
    thigh_ax.set_title(title)
    thigh_ax.set_ylabel("thigh [rad]")
    at_least(thigh_ax, MIN_ANGLE_SPAN)
    foot_ax.set_yticks([-i for i in range(len(run.layout.leg_names))],
                       run.layout.leg_names, fontsize=7)
    foot_ax.set_xlabel("t [s]")


def gait_diagrams(runs: Mapping[str, Run], gaits: Sequence[str]) -> Figure:
    """Fig. 12 / 15: per gait, measured thigh angles (rising = support) and the
    controller's footfalls (thick: support, dashed: swing); one legend of the legs."""
    fig = _figure(4.2 * len(gaits), 4.9)
    grid = fig.add_gridspec(2, len(gaits), height_ratios=(3, 2))
    for col, gait in enumerate(gaits):
        _gait_panel(fig.add_subplot(grid[0, col]), fig.add_subplot(grid[1, col]), runs[gait],
                    gait)
    names = runs[gaits[0]].layout.leg_names
    handles = [Line2D([], [], color=c, lw=2) for c in leg_colours(names)]
    fig.legend(handles, names, loc="outside upper center", ncols=len(names), fontsize=8)
    return fig


def transition(runs: Mapping[str, Run], switches: Sequence[float]) -> Figure:
    """Fig. 13: (a) commanded thigh angles, (b) body pitch, through walk → trot → gallop."""
    fig = _figure(9.5, 5.2)
    ax_thigh, ax_pitch = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    first = next(iter(runs.values()))
    for i, (leg, colour) in enumerate(zip(first.layout.leg_names,
                                          leg_colours(first.layout.leg_names), strict=True)):
        ax_thigh.plot(first.times, first.thigh_target[0, :, i], color=colour, lw=0.8,
                      label=leg)
    for label, run in runs.items():
        curve(ax_pitch, run.times, run.pitch[0], until(run.times, run.fell_at(0)),
              colour=CONTROLLER_COLOURS[label], label=label)
    for ax in (ax_thigh, ax_pitch):
        for at in switches:
            ax.axvline(at, color="grey", lw=0.8)
        legend_outside(ax)
        ax.grid(alpha=0.3)
        at_least(ax, MIN_ANGLE_SPAN)
    ax_thigh.set_ylabel("(a) thigh target [rad]")
    ax_pitch.set_ylabel("(b) pitch [rad]")
    ax_pitch.set_xlabel("t [s]  (grey: gait switches)")
    return fig


def slope(runs: Mapping[str, Run]) -> Figure:
    """Fig. 19: body pitch against the trunk's x over the slope device, per gait."""
    fig = _figure(9.5, 3.4 * len(runs))
    a, b, c, d = slope_device_x()
    for row, (gait, run) in enumerate(runs.items()):
        ax = fig.add_subplot(len(runs), 1, row + 1)
        for r, label in enumerate(("RG-CPG", "GD-CPG")):
            curve(ax, run.x[r], run.pitch[r], until(run.times, run.fell_at(r)),
                  colour=SLOPE_COLOURS[label], label=label)
        for x in (a, b, c, d):
            ax.axvline(x, color="grey", lw=0.6, ls="--")
        ax.set_title(f"{gait}: pitch over the slope device (dashed: ramp ends)")
        ax.set_xlabel("trunk x [m]")
        ax.set_ylabel("pitch [rad]")
        legend_outside(ax)
        ax.grid(alpha=0.3)
        at_least(ax, MIN_ANGLE_SPAN)
    return fig


def _by_gait(runs: Mapping[str, Sequence[Run]], rows: int, title: str) -> tuple[Figure, list[Axes]]:
    fig = _figure(9.5, 2.8 * rows * len(runs))
    axes = [fig.add_subplot(rows * len(runs), 1, i + 1) for i in range(rows * len(runs))]
    fig.suptitle(title)
    return fig, axes


def _controllers(ax: Axes, trio: Sequence[Run], values: Sequence[np.ndarray],
                 times: Sequence[np.ndarray], span: float) -> None:
    for run, label, t, v in zip(trio, CONTROLLERS, times, values, strict=False):
        curve(ax, t, v, until(t, run.fell_at(0)), colour=CONTROLLER_COLOURS[label],
              label=label)
    legend_outside(ax)
    ax.grid(alpha=0.3)
    at_least(ax, span)


def attitude(runs: Mapping[str, Sequence[Run]]) -> Figure:
    """Fig. 20–21: pitch and roll under the three controllers, walk and gallop."""
    fig, axes = _by_gait(runs, 2, "pitch and roll (Fig. 20, 21)")
    for g, (gait, trio) in enumerate(runs.items()):
        for k, name in enumerate(("pitch", "roll")):
            ax = axes[2 * g + k]
            _controllers(ax, trio, [getattr(r, name)[0] for r in trio],
                         [r.times for r in trio], MIN_ANGLE_SPAN)
            ax.set_ylabel(f"{gait} {name} [rad]")
    axes[-1].set_xlabel("t [s]")
    return fig


def yaw(runs: Mapping[str, Sequence[Run]]) -> Figure:
    """Fig. 22: yaw against the start heading under the three controllers."""
    fig, axes = _by_gait(runs, 1, "yaw (Fig. 22)")
    for ax, (gait, trio) in zip(axes, runs.items(), strict=True):
        _controllers(ax, trio, [r.yaw[0] for r in trio], [r.times for r in trio],
                     MIN_ANGLE_SPAN)
        ax.set_ylabel(f"{gait} yaw [rad]")
    axes[-1].set_xlabel("t [s]")
    return fig


def speed(runs: Mapping[str, Sequence[Run]]) -> Figure:
    """Fig. 23: forward speed along +x, averaged over one gait cycle."""
    fig, axes = _by_gait(runs, 1, "speed along +x, one-cycle average (Fig. 23)")
    for ax, (gait, trio) in zip(axes, runs.items(), strict=True):
        values, times = [], []
        for run in trio:
            n = min(max(1, round(period_of(run.robot, run.gait[0]) / run.dt)),
                    run.times.size - 1)
            values.append((run.x[0, n:] - run.x[0, :-n]) / (n * run.dt))
            times.append(run.times[n:])
        _controllers(ax, trio, values, times, MIN_SPEED_SPAN)
        ax.set_ylabel(f"{gait} speed [m/s]")
    axes[-1].set_xlabel("t [s]")
    return fig


def fitness_bars(scores: Mapping[str, Sequence[float]]) -> Figure:
    """Fig. 24: Eq. 18 per controller and gait; a run that fell has no score and is
    marked "fell" where its bar would stand."""
    fig = _figure(7.5, 3.2)
    ax = fig.add_subplot()
    width = 0.25
    for g, values in enumerate(scores.values()):
        for k, (value, label) in enumerate(zip(values, CONTROLLERS, strict=True)):
            where = g + (k - 1) * width
            if np.isfinite(value):
                ax.bar(where, value, width, color=CONTROLLER_COLOURS[label])
            else:
                ax.text(where, 0.0, "fell", ha="center", va="bottom", fontsize=7,
                        color=CONTROLLER_COLOURS[label], rotation=90)
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_xticks(range(len(scores)), list(scores))
    ax.set_ylabel("fitness, Eq. 18 [m/s]")
    ax.set_title("integrated motion performance (Fig. 24)")
    legend_outside(ax, [_swatch(CONTROLLER_COLOURS[c]) for c in CONTROLLERS], CONTROLLERS)
    ax.grid(alpha=0.3, axis="y")
    at_least(ax, MIN_SPEED_SPAN)
    return fig


def _swatch(colour: str) -> Line2D:
    """A legend handle: a thick line in ``colour``."""
    return Line2D([], [], color=colour, lw=6)
