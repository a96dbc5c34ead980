"""Figures of the paper experiments (Fig. 12, 13, 15, 19–24) from :mod:`calibration.paper`
runs, drawn on matplotlib's Agg canvas (no pyplot, no global backend switch)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from calibration.paper import CONTROLLERS, Run, period_of, slope_device_x

_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    return path


def _gait_panel(thigh_ax: Axes, foot_ax: Axes, run: Run, gait: str) -> None:
    """Thigh angles and footfall bars over the last two cycles (Fig. 12 / 15 style)."""
    period = period_of(run.robot, gait)
    keep = run.times > run.times[-1] - 2.0 * period
    t = run.times[keep]
    for i, leg in enumerate(run.layout.leg_names):
        colour = _COLOURS[i % len(_COLOURS)]
        thigh_ax.plot(t, run.thigh[0, keep, i], color=colour, label=leg, lw=1.2)
        support = run.support[0, keep, i]
        level = -i
        foot_ax.plot(t, np.where(support, level, np.nan), color=colour, lw=5,
                     solid_capstyle="butt")
        foot_ax.plot(t, np.where(support, np.nan, level), color="black", lw=0.7, ls="--")
    thigh_ax.set_title(f"{run.robot} {gait}")
    thigh_ax.set_ylabel("thigh [rad]")
    thigh_ax.legend(fontsize=6, ncol=3, loc="upper right")
    foot_ax.set_yticks([-i for i in range(len(run.layout.leg_names))],
                       run.layout.leg_names, fontsize=7)
    foot_ax.set_xlabel("t [s]")


def gait_diagrams(runs: dict[str, Run], gaits: Sequence[str], path: Path) -> Path:
    """Fig. 12 / 15: per gait, measured thigh angles (rising = support) and the
    controller's footfalls (thick: support, dashed: swing)."""
    fig = _figure(4.2 * len(gaits), 4.6)
    grid = fig.add_gridspec(2, len(gaits), height_ratios=(3, 2))
    for col, gait in enumerate(gaits):
        _gait_panel(fig.add_subplot(grid[0, col]), fig.add_subplot(grid[1, col]), runs[gait],
                    gait)
    return _save(fig, path)


def transition(runs: dict[str, Run], switches: Sequence[float], path: Path) -> Path:
    """Fig. 13: (a) commanded thigh angles, (b) body pitch, through walk → trot → gallop."""
    fig = _figure(9.0, 5.2)
    ax_thigh, ax_pitch = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    first = next(iter(runs.values()))
    for i, leg in enumerate(first.layout.leg_names):
        ax_thigh.plot(first.times, first.thigh_target[0, :, i], color=_COLOURS[i], lw=0.8,
                      label=leg)
    for (label, run), colour in zip(runs.items(), _COLOURS, strict=False):
        ax_pitch.plot(run.times, run.pitch[0], color=colour, lw=0.8, label=label)
        fell = run.fell_at(0)
        if np.isfinite(fell):
            ax_pitch.axvline(fell, color=colour, ls=":", lw=1.0)
    for ax in (ax_thigh, ax_pitch):
        for at in switches:
            ax.axvline(at, color="grey", lw=0.8)
        ax.legend(fontsize=7, loc="upper left", ncol=4)
        ax.grid(alpha=0.3)
    ax_thigh.set_ylabel("(a) thigh target [rad]")
    ax_pitch.set_ylabel("(b) pitch [rad]")
    ax_pitch.set_xlabel("t [s]  (grey: gait switches; dotted: fell)")
    return _save(fig, path)


def slope(runs: dict[str, Run], path: Path) -> Path:
    """Fig. 19: body pitch against the trunk's x over the slope device, per gait."""
    fig = _figure(9.0, 3.4 * len(runs))
    a, b, c, d = slope_device_x()
    for row, (gait, run) in enumerate(runs.items()):
        ax = fig.add_subplot(len(runs), 1, row + 1)
        for r, (label, colour) in enumerate(zip(("RG-CPG", "GD-CPG"), _COLOURS, strict=False)):
            ax.plot(run.x[r], run.pitch[r], color=colour, lw=0.8, label=label)
        for x in (a, b, c, d):
            ax.axvline(x, color="grey", lw=0.6, ls="--")
        ax.set_title(f"{gait}: pitch over the slope device (dashed: ramp ends)")
        ax.set_xlabel("trunk x [m]")
        ax.set_ylabel("pitch [rad]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _by_gait(runs: Mapping[str, Sequence[Run]], rows: int, title: str) -> tuple[Figure, list[Axes]]:
    fig = _figure(9.0, 2.8 * rows * len(runs))
    axes = [fig.add_subplot(rows * len(runs), 1, i + 1) for i in range(rows * len(runs))]
    fig.suptitle(title)
    return fig, axes


def attitude(runs: Mapping[str, Sequence[Run]], path: Path) -> Path:
    """Fig. 20–21: pitch and roll under the three controllers, walk and gallop."""
    fig, axes = _by_gait(runs, 2, "pitch and roll (Fig. 20, 21)")
    for g, (gait, trio) in enumerate(runs.items()):
        for k, name in enumerate(("pitch", "roll")):
            ax = axes[2 * g + k]
            for run, label, colour in zip(trio, CONTROLLERS, _COLOURS, strict=False):
                ax.plot(run.times, getattr(run, name)[0], color=colour, lw=0.7, label=label)
            ax.set_ylabel(f"{gait} {name} [rad]")
            ax.legend(fontsize=7, ncol=3)
            ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def yaw(runs: Mapping[str, Sequence[Run]], path: Path) -> Path:
    """Fig. 22: yaw against the start heading under the three controllers."""
    fig, axes = _by_gait(runs, 1, "yaw (Fig. 22)")
    for ax, (gait, trio) in zip(axes, runs.items(), strict=True):
        for run, label, colour in zip(trio, CONTROLLERS, _COLOURS, strict=False):
            ax.plot(run.times, run.yaw[0], color=colour, lw=0.8, label=label)
        ax.set_ylabel(f"{gait} yaw [rad]")
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def speed(runs: Mapping[str, Sequence[Run]], path: Path) -> Path:
    """Fig. 23: forward speed along +x, averaged over one gait cycle."""
    fig, axes = _by_gait(runs, 1, "speed along +x, one-cycle average (Fig. 23)")
    for ax, (gait, trio) in zip(axes, runs.items(), strict=True):
        for run, label, colour in zip(trio, CONTROLLERS, _COLOURS, strict=False):
            n = max(1, round(period_of(run.robot, run.gait[0]) / run.dt))
            if run.times.size > n:
                v = (run.x[0, n:] - run.x[0, :-n]) / (n * run.dt)
                ax.plot(run.times[n:], v, color=colour, lw=0.8, label=label)
        ax.set_ylabel(f"{gait} speed [m/s]")
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def fitness_bars(scores: dict[str, Sequence[float]], path: Path) -> Path:
    """Fig. 24: Eq. 18 per controller and gait (a fall shows as a zero-height red bar)."""
    fig = _figure(7.0, 3.2)
    ax = fig.add_subplot()
    width = 0.25
    for g, values in enumerate(scores.values()):
        for k, (value, label) in enumerate(zip(values, CONTROLLERS, strict=True)):
            shown = value if np.isfinite(value) else 0.0
            ax.bar(g + (k - 1) * width, shown, width, color=_COLOURS[k],
                   label=label if g == 0 else None,
                   edgecolor="red" if not np.isfinite(value) else None)
    ax.set_xticks(range(len(scores)), list(scores))
    ax.set_ylabel("fitness, Eq. 18 [m/s]")
    ax.set_title("integrated motion performance (Fig. 24)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)
