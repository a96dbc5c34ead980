"""What every gaitd figure draws the same way: leg colours, angle axes, legends, falls.

``gaitd plot`` (:mod:`firmware_host.recording.plot`) and ``gaitd bench paper``
(:mod:`calibration.paper_figures`) both take their leg colours from :func:`leg_colour`,
so a leg has one colour in every picture of the project, whichever robot it belongs to.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from matplotlib.artist import Artist
from matplotlib.axes import Axes

LEG_COLOURS: dict[str, str] = {
    "FL": "tab:red", "FR": "tab:blue", "RL": "tab:green", "RR": "tab:orange",
    "ML": "tab:purple", "MR": "tab:brown",
}
"""The shipped robots' legs by name (quadruped FL, FR, RL, RR; hexapod also ML, MR)."""
_OTHER_COLOURS = ("tab:pink", "tab:olive", "tab:cyan", "tab:gray")

MIN_ANGLE_SPAN = 0.05
"""[rad] smallest y range of an angle axis: a quantity that stays within numerical noise
of zero (a symmetric gait's roll, ±1e-15 rad) is drawn as the flat line it is, not blown
up to fill the axes."""
MIN_SPEED_SPAN = 0.05  # [m/s], likewise for speed axes
FALL_MARKER = "X"  # drawn where a curve stops because the robot fell


def leg_colour(name: str, index: int) -> str:
    """The colour of leg ``name``; a leg the shipped robots do not have takes one by its
    ``index`` in its robot's leg order."""
    return LEG_COLOURS.get(name, _OTHER_COLOURS[index % len(_OTHER_COLOURS)])


def leg_colours(names: Sequence[str]) -> list[str]:
    """:func:`leg_colour` of every leg of a robot, in its order."""
    return [leg_colour(name, i) for i, name in enumerate(names)]


def at_least(ax: Axes, span: float) -> None:
    """Widen the y range of ``ax`` about its middle to ``span`` if it is narrower."""
    low, high = ax.get_ylim()
    if high - low < span:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - 0.5 * span, middle + 0.5 * span)


def legend_outside(ax: Axes, handles: Sequence[Artist] | None = None,
                   labels: Sequence[str] | None = None) -> None:
    """The legend of ``ax`` (of its labelled artists, or ``handles`` with ``labels``) to
    the right of it, where it covers no curve."""
    if handles is None or labels is None:
        handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0, fontsize=7)


def until(times: npt.NDArray[np.float64], fell_at: float) -> int:
    """How many samples of ``times`` [s] to draw: all of them, or up to and including the
    first at or after ``fell_at`` [s] (NaN: the robot did not fall)."""
    if np.isnan(fell_at):
        return len(times)
    return int(np.searchsorted(times, fell_at)) + 1


def curve(ax: Axes, x: npt.ArrayLike, y: npt.ArrayLike, end: int, *, colour: str,
          label: str, lw: float = 0.8) -> None:
    """``y`` over ``x`` for the first ``end`` samples; if that cuts the curve short (the
    robot fell), a :data:`FALL_MARKER` where it stops: lying on the ground, the body's
    attitude and speed say nothing about the controller."""
    xs, ys = np.asarray(x)[:end], np.asarray(y)[:end]
    fell = end < np.size(x)
    ax.plot(xs, ys, color=colour, lw=lw, label=f"{label} (× fell)" if fell else label)
    if fell and xs.size:
        ax.plot(xs[-1:], ys[-1:], ls="none", marker=FALL_MARKER, ms=8, color=colour,
                markeredgecolor="black", markeredgewidth=0.6)
