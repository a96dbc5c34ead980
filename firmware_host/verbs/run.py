"""``gaitd run --config FILE``: the service on the robot's hardware (what systemd starts)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drivers.errors import DeviceError
from firmware_host.budget import bus_budgets
from firmware_host.description.load import load_description
from firmware_host.description.reader import ConfigError
from firmware_host.link.cliargs import add_robot_link_arguments, robot_link_overrides
from firmware_host.link.errors import LinkError
from firmware_host.recording.recover import recover_torn_files
from firmware_host.runner import open_links, print_summary, run_service


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run the service on the robot described by --config",
        description=(
            "Open the Zenoh link, the recorder and every device of the description, tell "
            "systemd READY=1, and run the control loop: init (read the joints), stand-up, "
            "stand; walk on command. SIGTERM or Ctrl-C walks the robot down (stop, stand, "
            "rest, unload) and exits 0. Exit 2: invalid description; 1: a device or the "
            "network could not be brought up."
        ),
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        required=True,
        help="robot description (TOML), e.g. /etc/gaitd/robot.toml",
    )
    parser.add_argument(
        "--record",
        metavar="PATH",
        help="record to this MCAP file or directory (default: the "
        "description's [recording] directory)",
    )
    parser.add_argument("--no-record", action="store_true", help="do not record this run")
    add_robot_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        description = load_description(args.config)
        bus_budgets(description)  # an overbooked CAN bus is refused before anything opens
    except ConfigError as err:
        print(f"gaitd run: {err}", file=sys.stderr)
        return 2
    record = None
    if not args.no_record and (args.record or description.recording.enabled):
        record = args.record or description.recording.directory
        if Path(record).is_dir():
            _recover_torn(record)
    try:
        links = open_links(
            description, network=True, overrides=robot_link_overrides(args), record=record
        )
    except (LinkError, OSError, ValueError) as err:
        print(f"gaitd run: {err}", file=sys.stderr)
        return 1
    try:
        summary = run_service(description, links)
    except DeviceError as err:
        print(f"gaitd run: {err}", file=sys.stderr)
        return 1
    finally:
        links.close()
    print_summary(summary)
    return 0


def _recover_torn(directory: str) -> None:
    """Files of an earlier run cut short by a crash or power loss are repaired first."""
    for report in recover_torn_files(directory):
        outcome = report.error or f"kept {report.messages} messages"
        print(f"gaitd run: recovered torn recording {report.source}: {outcome}", file=sys.stderr)
