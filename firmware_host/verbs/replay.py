"""``gaitd replay FILE --verify | --publish``: check a recording, or play it back on Zenoh."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.gaits import gaits_for
from firmware_host.app import layout_of
from firmware_host.description.load import parse_description
from firmware_host.description.reader import ConfigError
from firmware_host.link.cliargs import add_robot_link_arguments, robot_link_overrides
from firmware_host.link.commands import CommandSpec
from firmware_host.link.config import LinkConfig
from firmware_host.link.errors import LinkError
from firmware_host.link.robot import RobotLink
from firmware_host.recording.reader import RecordingError, read_recording
from firmware_host.replay import publish, verify


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="re-run a recording's controller ticks (--verify) or republish it (--publish)",
        description=(
            "--verify rebuilds the controller from the robot description stored in FILE, "
            "re-runs every tick on the recorded dt, commands and attitude, and reports the "
            "first tick and joint where the output differs (exit 1) or that all match "
            "exactly (exit 0). --publish puts the recorded telemetry and status back on "
            "Zenoh with the original timing, so 'gaitd watch' sees the run as if live."
        ),
    )
    parser.add_argument("file", metavar="FILE", help="an MCAP file recorded by gaitd")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--verify", action="store_true", help="re-run and compare every tick")
    mode.add_argument("--publish", action="store_true", help="republish on Zenoh")
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="with --publish: play X times faster (default 1)",
    )
    add_robot_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        recording = read_recording(args.file)
        if args.verify:
            result = verify(recording)
        else:
            return _publish(args, recording)
    except (RecordingError, ConfigError, ValueError) as err:
        print(f"gaitd replay: {err}", file=sys.stderr)
        return 2
    if result.mismatch is not None:
        print(f"gaitd replay: {args.file}: {result.mismatch}", file=sys.stderr)
        return 1
    print(f"{args.file}: {result.replayed} controller ticks of {result.ticks} replayed, "
          f"all identical{not_replayed(result.not_stepped)}")
    return 0


def not_replayed(not_stepped: Mapping[str, int]) -> str:
    """``"; 203 ticks in init/standup/rest are not controller ticks (...)"``, or ``""``."""
    if not not_stepped:
        return ""
    modes = "/".join(not_stepped)
    return (f"; {sum(not_stepped.values())} ticks in {modes} are not controller ticks (the "
            "controller runs while standing, walking and stopping; the others ramp a pose or "
            "hold one)")


def _publish(args: argparse.Namespace, recording: Any) -> int:
    if recording.description_toml is None:
        raise RecordingError(f"{args.file}: the robot description is missing")
    description = parse_description(recording.description_toml, f"{args.file} (stored)")
    config = LinkConfig.from_description(
        description.zenoh, description.robot_id, robot_link_overrides(args), Path(args.file)
    )
    spec = CommandSpec(gaits=tuple(gaits_for(layout_of(description))))
    try:
        link = RobotLink.open(config, spec)
    except LinkError as err:
        print(f"gaitd replay: {err}", file=sys.stderr)
        return 1
    refusal = f"this is a replay of {args.file}; it takes no commands"

    def put(stream: str, payload: Mapping[str, Any]) -> None:
        now = time.monotonic()
        for command in link.poll(8):
            command.reject(refusal)
        if stream == "status":
            link.status(payload, now)
        else:
            link.publish(stream, payload, now)

    try:
        sent = publish(recording, put, speed=args.speed)
    finally:
        link.close()
    print(f"{args.file}: {sent} ticks republished as robot {config.keys.robot_id!r}")
    return 0
