"""``gaitd plot``: a recording as one picture (issue 7).

Top: the gait diagram, one row per leg, as the paper draws its motion-state diagrams
(Fig. 12 quadruped, Fig. 15 hexapod): a thick coloured bar while the leg supports, a
thin black dashed line while it swings. Middle: joint targets over time, one panel per
joint role (thigh, knee, ...), one colour per leg, the colours ``gaitd bench paper``
draws them in (:mod:`calibration.figure_style`; measured positions dotted where the file
has them). Bottom: body attitude (roll, pitch, yaw).

Drawn with matplotlib's Agg canvas directly (no pyplot, no global backend switch).
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from calibration.figure_style import leg_colours
from controllers.layout import ROLES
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


def _window(ticks: TickTable, start: float | None, end: float | None) -> npt.NDArray[np.intp]:
    mask = np.ones(len(ticks), dtype=bool)
    if start is not None:
        mask &= ticks.t >= start
    if end is not None:
        mask &= ticks.t <= end
    return np.flatnonzero(mask)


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
    groups = joint_groups(recording)
    legs = recording.layout.leg_names
    t = ticks.t[rows]
    thin = rows[:: max(1, len(rows) // MAX_POINTS)]
    colours = leg_colours(legs)

    fig = Figure(figsize=(12, 3 + 2.2 * (len(groups) + 1)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(groups) + 2, 1, sharex=True,
                        height_ratios=[1.2, *([1.0] * len(groups)), 0.9])
    fig.suptitle(f"{recording.robot_id}: {Path(recording.path).name} "
                 f"(gaitd {recording.software_version}, start {recording.start_time})")

    gait = axes[0]
    for leg in range(len(legs)):
        y = len(legs) - 1 - leg
        gait.hlines(y, t[0], t[-1], colors="black", linestyles="dashed", linewidth=0.7)
        bars = support_intervals(t, ticks.support[rows, leg])
        gait.broken_barh(bars, (y - 0.3, 0.6), facecolors=colours[leg])
    gait.set_yticks(range(len(legs)), labels=list(reversed(legs)))
    gait.set_ylim(-0.6, len(legs) - 0.4)
    gaits = ", ".join(dict.fromkeys(g for g in np.asarray(ticks.gait)[rows] if g)) or "-"
    gait.set_title(f"gait diagram (bar = support, dashed = swing); gait: {gaits}")

    for ax, (role, members) in zip(axes[1:-1], groups.items(), strict=True):
        for joint, leg in members:
            _curve(ax, ticks, thin, joint, colour=colours[leg], label=legs[leg])
        ax.set_ylabel(f"{role} [rad]")
        ax.legend(loc="upper right", fontsize="small", ncols=min(len(members), 6))

    att = axes[-1]
    if ticks.has_attitude[rows].any():
        for k, axis in enumerate(("roll", "pitch", "yaw")):
            att.plot(ticks.t[thin], ticks.attitude[thin, k], label=axis, linewidth=0.9)
        att.legend(loc="upper right", fontsize="small", ncols=3)
    else:
        att.text(0.5, 0.5, "no attitude in this recording", ha="center", va="center",
                 transform=att.transAxes)
    att.set_ylabel("attitude [rad]")
    att.set_xlabel("time since the recording started [s]")
    out = Path(output)
    fig.savefig(out, dpi=110)
    return out


def _curve(ax: Any, ticks: TickTable, rows: npt.NDArray[np.intp], joint: int, *, colour: str,
           label: str) -> None:
    ax.plot(ticks.t[rows], ticks.target[rows, joint], color=colour, linewidth=0.9, label=label)
    measured = ticks.measured[rows, joint]
    if np.isfinite(measured).any():
        ax.plot(ticks.t[rows], measured, color=colour, linewidth=0.7, linestyle=":")
