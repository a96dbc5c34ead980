"""``gaitd demo``: print a gait computed by the controller alone, no hardware, no service.

Steps :class:`controllers.locomotion.Locomotion` for one of the shipped robots and prints,
every tenth of a second of controller time, each leg's network phase, whether it is in
support or swing, and its thigh joint target. The robot starts standing, so the first
rows show the amplitude rising through the filters of Eq. 1.
"""

from __future__ import annotations

import argparse
import math

from controllers.gaits import gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import GaitCommand, Locomotion

ROBOTS = {"hexapod": (hexapod_layout, "tripod"), "quadruped": (quadruped_layout, "walk")}
PRINT_EVERY_S = 0.1


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="print a gait computed by the controller alone (no hardware)",
        description=(
            "Step the GD-CPG controller for a shipped robot and print, per leg, the "
            "network phase, support (S) or swing (w) and the thigh joint target in "
            "radians. Default: the hexapod walking the tripod gait for 3 s."
        ),
    )
    parser.add_argument("--robot", choices=sorted(ROBOTS), default="hexapod",
                        help="which robot (default hexapod)")
    parser.add_argument("--gait", help="gait preset (default tripod / walk)")
    parser.add_argument("--duration", type=float, default=3.0,
                        help="seconds of controller time to run (default 3)")
    parser.add_argument("--rate", type=float, default=50.0,
                        help="control rate in Hz (default 50)")
    parser.set_defaults(func=run)


def _header(layout: RobotLayout) -> str:
    cells = "".join(f" | {leg:<16}" for leg in layout.leg_names)
    return f"  t [s]{cells}\n       " + " | phase  S/w thigh" * len(layout.legs)


def run(args: argparse.Namespace) -> int:
    make_layout, default_gait = ROBOTS[args.robot]
    layout = make_layout()
    gaits = gaits_for(layout)
    gait = args.gait or default_gait
    if gait not in gaits:
        print(f"gaitd demo: unknown gait {gait!r} for the {args.robot}; "
              f"known gaits: {', '.join(gaits)}")
        return 2
    for name in ("duration", "rate"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0.0):
            print(f"gaitd demo: --{name} must be a positive number, got {value}")
            return 2
    preset = gaits[gait]
    loco = Locomotion(layout, gaits, gait=gait)
    command = GaitCommand(gait)
    thighs = [layout.joint_names.index(f"{leg}_thigh") for leg in layout.leg_names]
    dt = 1.0 / args.rate
    ticks = round(args.duration * args.rate)
    every = max(1, round(PRINT_EVERY_S * args.rate))
    print(f"gaitd demo: {args.robot}, {gait} gait ({preset.source}), "
          f"{preset.frequency_hz:.2f} Hz, duty {preset.duty:.2f}, "
          f"{args.duration:g} s at {args.rate:g} Hz")
    print(_header(layout))
    for tick in range(1, ticks + 1):
        out = loco.step(dt, command, None)
        if tick % every:
            continue
        phase, support = loco.phase[0], loco.support[0]
        cells = "".join(
            f" | {phase[i]:5.2f}  {'S' if support[i] else 'w'}  {out.position[0, j]:+6.3f}"
            for i, j in enumerate(thighs)
        )
        print(f"{tick * dt:7.2f}{cells}")
    return 0
