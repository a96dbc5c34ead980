"""``gaitd urdf``: the URDF of a robot description (issue 14)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    shipped_description_path,
)
from firmware_host.description.reader import ConfigError
from firmware_host.description.urdf import urdf_xml

EXIT_USAGE = 2


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "urdf",
        help="write the URDF of a robot description (legs, joints with limits, geometry)",
        description=(
            "Write a URDF built from the robot description: a link per leg segment with "
            "the description's lengths, the trunk and the feet, and a revolute joint per "
            "joint with its limits, speed and actuator torque. Joint names are the "
            "description's; gaitd foxglove serves the same URDF to Foxglove's 3D panel."
        ),
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--robot", choices=SHIPPED_ROBOTS, default="hexapod",
                        help="shipped robot description (default hexapod)")
    source.add_argument("--config", metavar="FILE", type=Path,
                        help="robot description file instead of a shipped one")
    parser.add_argument("-o", "--output", metavar="FILE", type=Path,
                        help="write to FILE (default: standard output)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = args.config or shipped_description_path(args.robot)
    try:
        text = urdf_xml(load_description(path))
    except ConfigError as err:
        print(f"gaitd urdf: {err}", file=sys.stderr)
        return EXIT_USAGE
    if args.output is None:
        sys.stdout.write(text)
        return 0
    try:
        args.output.write_text(text)
    except OSError as err:
        print(f"gaitd urdf: cannot write {args.output}: {err.strerror}", file=sys.stderr)
        return EXIT_USAGE
    return 0
