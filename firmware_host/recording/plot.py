"""``gaitd plot``: a recording as one picture (issue 7).

Top: the gait diagram, one row per leg, as the paper draws its motion-state diagrams
(Fig. 12 quadruped, Fig. 15 hexapod): a thick coloured bar while the leg supports, a
thin black dashed line while it swings. Middle: joint angles over time, a row of panels
per joint role (thigh, knee, ...) and a column per leg group (front, middle, rear: the
left and right leg of a pair), one colour per leg, the colours ``gaitd bench paper``
draws them in (:mod:`calibration.figure_style`); targets solid, measured positions dotted
where the file has them. No target is drawn while nothing is driven (``init``,
``unloaded``: the loop's target is a placeholder there, not a pose). Bottom: body attitude
(roll, pitch, yaw) in degrees. Every panel is shaded by the robot's mode (stand, walk,
rest, e-stop), and the figure's legend says what the line styles and shades mean.

Drawn with matplotlib's Agg canvas directly (no pyplot, no global backend switch).
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from calibration.figure_style import leg_colours
from controllers.layout import POSITIONS, ROLES
from firmware_host.recording.reader import Recording, TickTable

MAX_POINTS = 20_000
"""Curves are thinned to about this many points per line; bars use every tick."""

_ROLE_ORDER = ROLES


def joint_groups(recording: Recording) -> dict[str, list[tuple[int, int]]]:
    """Joints by role: role → [(joint index, leg index)], from the description's
    ``[[joints]]`` (name, leg, role). Without them, joints are taken to be listed leg by
    leg, the same number per leg, and named by their place in the leg."""
    layout = recording.layout
    try:
        joints = tomllib.loads(recording.description_toml or "").get("joints", [])
        roles = {j["name"]: (j["role"], j["leg"]) for j in joints}
        groups: dict[str, list[tuple[int, int]]] = {}
        for index, name in enumerate(layout.joint_names):
            role, leg = roles[name]
            groups.setdefault(role, []).append((index, layout.leg_names.index(leg)))
        return dict(sorted(groups.items(), key=lambda item: _rank(item[0])))
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError, AttributeError):
        pass
    n_joints, n_legs = len(layout.joint_names), len(layout.leg_names)
    if n_joints % n_legs:
        return {"joints": [(i, i % n_legs) for i in range(n_joints)]}
    per_leg = n_joints // n_legs
    return {f"joint {k + 1} of each leg": [(leg * per_leg + k, leg) for leg in range(n_legs)]
            for k in range(per_leg)}


def _rank(role: str) -> int:
    return _ROLE_ORDER.index(role) if role in _ROLE_ORDER else len(_ROLE_ORDER)


def support_intervals(t: npt.NDArray[np.float64], support: npt.NDArray[np.bool_]
                      ) -> list[tuple[float, float]]:
    """(start, duration) [s] of each run of support in one leg's (N,) series; a run
    lasts until the next tick after its last support tick."""
    if len(t) == 0:
        return []
    edges = np.flatnonzero(np.diff(support.astype(np.int8))) + 1
    bounds = np.concatenate(([0], edges, [len(t)]))
    end_times = np.append(t[1:], t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    return [(float(t[a]), float(end_times[b - 1] - t[a]))
            for a, b in itertools.pairwise(bounds) if support[a]]


def leg_groups(recording: Recording) -> dict[str, list[int]]:
    """Legs by position, front to rear: ``"front legs"`` → [leg index, ...] (the left and
    right leg of a pair), from the description's ``[[legs]]``; one group of every leg
    without them."""
    names = recording.layout.leg_names
    try:
        legs = tomllib.loads(recording.description_toml or "").get("legs", [])
        position = {leg["name"]: leg["position"] for leg in legs}
        groups: dict[str, list[int]] = {}
        for order in POSITIONS:
            members = [i for i, name in enumerate(names) if position[name] == order]
            if members:
                groups[f"{order} legs"] = members
        if sum(len(m) for m in groups.values()) == len(names):
            return groups
    except (tomllib.TOMLDecodeError, KeyError, TypeError, AttributeError):
        pass
    return {"legs": list(range(len(names)))}


MODE_SHADES: dict[str, tuple[str, str]] = {
    "standup": ("stand", "#e6e6e6"), "stand": ("stand", "#e6e6e6"),
    "stopping": ("stand", "#e6e6e6"), "walk": ("walk", "#dff0d8"),
    "rest": ("rest", "#d9e8f5"), "estop": ("e-stop", "#f6d5d5"),
}
"""Mode → (phase named in the legend, shade); init and unloaded are left white."""
UNDRIVEN_MODES = frozenset({"init", "unloaded"})


def mode_spans(t: npt.NDArray[np.float64], modes: Sequence[str]
               ) -> list[tuple[str, float, float]]:
    """(mode, start, end) [s] of each run of one mode; a run ends where the next begins."""
    spans: list[tuple[str, float, float]] = []
    for k, mode in enumerate(modes):
        if spans and spans[-1][0] == mode:
            continue
        if spans:
            spans[-1] = (spans[-1][0], spans[-1][1], float(t[k]))
        spans.append((mode, float(t[k]), float(t[-1])))
    return spans


def _window(ticks: TickTable, start: float | None, end: float | None) -> npt.NDArray[np.intp]:
    mask = np.ones(len(ticks), dtype=bool)
    if start is not None:
        mask &= ticks.t >= start
    if end is not None:
        mask &= ticks.t <= end
    return np.flatnonzero(mask)


def title(recording: Recording) -> str:
    """``hexapod: run.mcap, 2026-12-17 02:00:25 UTC (gaitd 0.1.0)``: the start to the
    second (the file's own stamp carries nanoseconds)."""
    stamp = recording.start_time
    try:
        when = datetime.fromisoformat(stamp[:19]).strftime("%Y-%m-%d %H:%M:%S UTC")
    except (TypeError, ValueError):
        when = str(stamp)
    return (f"{recording.robot_id}: {Path(recording.path).name}, {when} "
            f"(gaitd {recording.software_version})")


def plot_recording(recording: Recording, output: str | Path, *, start: float | None = None,
                   end: float | None = None) -> Path:
    """Draw ``recording`` between loop times ``start`` and ``end`` [s] into the PNG
    ``output``; raises :class:`ValueError` when that window holds no tick."""
    ticks = recording.ticks
    rows = _window(ticks, start, end)
    if len(rows) == 0:
        raise ValueError(f"{recording.path}: no tick between {start} and {end} s "
                         f"(the file holds {ticks.t[0] if len(ticks) else 0:.3f} to "
                         f"{ticks.t[-1] if len(ticks) else 0:.3f} s)")
    roles = joint_groups(recording)
    pairs = leg_groups(recording)
    legs = recording.layout.leg_names
    t = ticks.t[rows]
    thin = rows[:: max(1, len(rows) // MAX_POINTS)]
    colours = leg_colours(legs)
    modes = np.asarray(ticks.mode)
    spans = mode_spans(t, list(modes[rows]))

    fig = Figure(figsize=(4 + 3 * len(pairs), 3 + 2.2 * (len(roles) + 1)), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(roles) + 2, len(pairs),
                            height_ratios=[1.2, *([1.0] * len(roles)), 0.9])
    gait = fig.add_subplot(grid[0, :])
    fig.suptitle(title(recording))
    _gait_diagram(gait, ticks, rows, legs, colours)

    driven = ~np.isin(modes[thin], list(UNDRIVEN_MODES))
    panels = [gait]
    for r, (role, members) in enumerate(roles.items()):
        leg_of = {leg: joint for joint, leg in members}
        for c, (group, in_group) in enumerate(pairs.items()):
            ax = fig.add_subplot(grid[1 + r, c], sharex=gait)
            panels.append(ax)
            for leg in in_group:
                if leg in leg_of:
                    _curve(ax, ticks, thin, leg_of[leg], driven, colour=colours[leg],
                           label=legs[leg])
            if r == 0:
                ax.set_title(group)
            if c == 0:
                ax.set_ylabel(f"{role} [rad]")
            ax.legend(loc="upper right", fontsize="small", ncols=len(in_group))

    att = fig.add_subplot(grid[-1, :], sharex=gait)
    panels.append(att)
    _attitude(att, ticks, rows, thin)
    _shade(panels, spans)
    fig.legend(handles=_key(spans), loc="outside lower center", ncols=8, fontsize="small")
    out = Path(output)
    fig.savefig(out, dpi=110)
    return out


def _gait_diagram(ax: Any, ticks: TickTable, rows: npt.NDArray[np.intp], legs: Sequence[str],
                  colours: Sequence[str]) -> None:
    t = ticks.t[rows]
    for leg in range(len(legs)):
        y = len(legs) - 1 - leg
        ax.hlines(y, t[0], t[-1], colors="black", linestyles="dashed", linewidth=0.7)
        bars = support_intervals(t, ticks.support[rows, leg])
        ax.broken_barh(bars, (y - 0.3, 0.6), facecolors=colours[leg])
    ax.set_yticks(range(len(legs)), labels=list(reversed(legs)))
    ax.set_ylim(-0.6, len(legs) - 0.4)
    gaits = ", ".join(dict.fromkeys(g for g in np.asarray(ticks.gait)[rows] if g)) or "-"
    ax.set_title(f"gait diagram (bar = support, dashed = swing); gait: {gaits}")


def _attitude(ax: Any, ticks: TickTable, rows: npt.NDArray[np.intp],
              thin: npt.NDArray[np.intp]) -> None:
    if ticks.has_attitude[rows].any():
        for k, axis in enumerate(("roll", "pitch", "yaw")):
            ax.plot(ticks.t[thin], np.degrees(ticks.attitude[thin, k]), label=axis,
                    linewidth=0.9)
        ax.legend(loc="upper right", fontsize="small", ncols=3)
    else:
        ax.text(0.5, 0.5, "no attitude in this recording", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_ylabel("attitude [°]")
    ax.set_xlabel("time since the recording started [s]")


def _shade(panels: Sequence[Any], spans: Sequence[tuple[str, float, float]]) -> None:
    for mode, begin, finish in spans:
        if mode in MODE_SHADES and finish > begin:
            for ax in panels:
                ax.axvspan(begin, finish, color=MODE_SHADES[mode][1], zorder=0, linewidth=0)


def _key(spans: Sequence[tuple[str, float, float]]) -> list[Any]:
    """Legend handles: the line styles, then the shade of each phase the plot shows."""
    handles: list[Any] = [
        Line2D([], [], color="black", linewidth=0.9, label="target (solid)"),
        Line2D([], [], color="black", linewidth=0.9, linestyle=":", label="measured (dotted)"),
    ]
    shown = dict.fromkeys(MODE_SHADES[m] for m, _, _ in spans if m in MODE_SHADES)
    handles += [Patch(color=shade, label=phase) for phase, shade in shown]
    return handles


def _curve(ax: Any, ticks: TickTable, rows: npt.NDArray[np.intp], joint: int,
           driven: npt.NDArray[np.bool_], *, colour: str, label: str) -> None:
    target = np.where(driven, ticks.target[rows, joint], np.nan)
    ax.plot(ticks.t[rows], target, color=colour, linewidth=0.9, label=label)
    measured = ticks.measured[rows, joint]
    if np.isfinite(measured).any():
        ax.plot(ticks.t[rows], measured, color=colour, linewidth=0.7, linestyle=":")
