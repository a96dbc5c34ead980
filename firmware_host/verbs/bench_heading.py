"""``gaitd bench heading``: yaw drift and the heading step in the twin (issue 12)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import get_args

from calibration import heading
from calibration.episode import Robot
from controllers.feedback import FeedbackGains
from controllers.gaits import gaits_for
from firmware_host.app import layout_of
from firmware_host.description.load import load_description, shipped_description_path


def register(tasks: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = tasks.add_parser(
        "heading",
        help="yaw drift over 30 s and the step to heading 0.5 rad, per gait, in the twin",
        description=(
            "Measure the yaw feedback in the MuJoCo twin with the shipped descriptions' "
            "gains ([feedback.GAIT], else the gait preset's): for each hexapod gait the yaw "
            f"drift over {heading.FULL.drift:g} s walking with heading 0, and for every "
            f"gait of both robots the step to heading {heading.STEP_HEADING:g} rad "
            f"commanded after {heading.FULL.lead:g} s of walking: the time until the yaw "
            f"stays within {heading.TOLERANCE:g} rad of it, and the final error. Prints a "
            "table with a verdict against issue 12's targets (|drift| < "
            f"{heading.DRIFT_LIMIT:g} rad, reached within {heading.REACH_LIMIT:g} s). "
            "--ky runs each selected gait with those k_y instead, one batched run (the "
            "sweep that chose the shipped gains). --quick: short runs for CI, figures "
            "indicative only."
        ),
    )
    parser.add_argument("--quick", action="store_true",
                        help="short runs: seconds, not minutes; figures indicative only")
    parser.add_argument("--robot", choices=get_args(Robot), action="append",
                        help="only this robot (repeatable; default both)")
    parser.add_argument("--gait", action="append", metavar="GAIT",
                        help="only this gait (repeatable; default every gait of the robots)")
    parser.add_argument("--ky", metavar="LIST",
                        help="comma-separated k_y values to run in place of the shipped one")
    parser.set_defaults(func=run)


def shipped_gains(robot: Robot) -> dict[str, FeedbackGains]:
    """Feedback gains per gait as the service uses them for the shipped robot: the
    description's ``[feedback.GAIT]``, else the gait preset's (``app.build_locomotion``)."""
    description = load_description(shipped_description_path(robot))
    presets = gaits_for(layout_of(description))
    given = dict(description.feedback)
    return {name: FeedbackGains(given[name].kp, given[name].kr, given[name].ky)
            if name in given else presets[name].gains for name in heading.GAITS[robot]}


def _selection(args: argparse.Namespace) -> list[tuple[Robot, str]] | str:
    robots: list[Robot] = args.robot or list(heading.GAITS)
    known = {g for r in robots for g in heading.GAITS[r]}
    for gait in args.gait or ():
        if gait not in known:
            return (f"unknown gait {gait!r} for {', '.join(robots)}; "
                    f"known: {', '.join(sorted(known))}")
    return [(r, g) for r in robots for g in heading.GAITS[r] if not args.gait or g in args.gait]


def _kys(text: str | None) -> list[float] | str | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        return f"--ky must be comma-separated numbers, got {text!r}"
    if not values or not all(math.isfinite(v) for v in values):
        return f"--ky must be finite numbers, got {text!r}"
    return values


def run(args: argparse.Namespace) -> int:
    only, kys = _selection(args), _kys(args.ky)
    for problem in (only, kys):
        if isinstance(problem, str):
            print(f"gaitd bench heading: {problem}", file=sys.stderr)
            return 2
    assert not isinstance(only, str) and not isinstance(kys, str)
    durations = heading.QUICK if args.quick else heading.FULL
    gains = {robot: shipped_gains(robot) for robot in {r for r, _ in only}}
    start = time.perf_counter()
    rows = heading.bench(gains, durations, kys, only)
    print(heading.table(rows, durations))
    print(f"\n{len(rows)} rows in {time.perf_counter() - start:.0f} s of wall time"
          + (" (--quick: short runs, figures indicative only)" if args.quick else ""))
    return 0
