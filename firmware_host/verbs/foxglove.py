"""``gaitd foxglove``: a live Foxglove view of one robot (issue 14).

A Foxglove WebSocket server fed from the robot's Zenoh telemetry (the client of ``gaitd
watch``), with the recording's topics and schemas (``/tick``, ``/status``, ``/log``,
``/tf``) plus ``/joint_states``, ``/gait`` and the URDF on ``/robot_description``
(:mod:`firmware_host.liveview`). It finds the robot as ``gaitd watch`` does, follows it
across restarts, and runs until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from types import FrameType

from firmware_host.description.kinematics import build_chain
from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    shipped_description_path,
)
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError
from firmware_host.description.urdf import chain_urdf
from firmware_host.extras import require
from firmware_host.link.cliargs import (
    EXIT_USAGE,
    add_operator_arguments,
    choose_robot,
    exit_code,
    operator_config,
)
from firmware_host.link.errors import LinkError
from firmware_host.link.keys import STREAMS
from firmware_host.link.operator import OperatorLink

DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket connection


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "foxglove",
        help="live Foxglove view of one robot (WebSocket server: 3D model, gait, attitude, log)",
        description=(
            "Serve one robot's Zenoh telemetry to Foxglove over the Foxglove WebSocket "
            "protocol: /tick, /status, /log and /tf as in a recording, plus /joint_states, "
            "/gait (the gait diagram) and the robot's URDF on /robot_description, with a "
            "/tf frame per joint so the 3D panel moves the legs. Open Foxglove on "
            "ws://HOST:PORT (docs/foxglove/layout.json is a ready layout). Keeps running "
            "across robot restarts until Ctrl-C."
        ),
    )
    parser.add_argument("--config", metavar="FILE", type=Path,
                        help="the robot's description (default: the shipped description "
                             "of the robot's id, hexapod or quadruped)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; 0.0.0.0 for every "
                             "interface: anyone who reaches it sees the robot)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"WebSocket port (default {DEFAULT_PORT}; 0 picks a free one)")
    add_operator_arguments(parser, timeout=5.0)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    require("foxglove", needed_for="gaitd foxglove")
    # Imported here: foxglove-sdk is an extra, and `gaitd --help` imports every verb.
    from firmware_host.liveview.server import LiveServer, serve  # noqa: PLC0415
    from firmware_host.liveview.translate import LiveTranslator  # noqa: PLC0415

    if not 0 <= args.port <= 65535:
        print(f"gaitd foxglove: --port {args.port} is not a TCP port (0-65535)", file=sys.stderr)
        return EXIT_USAGE
    stopping = _stop_on_sigterm()
    try:
        with OperatorLink.open(operator_config(args), require_peer=False) as op:
            robot = choose_robot(op, args.robot, args.timeout)
            description = _description(args.config, robot)
            urdf_chain = build_chain(description)
            feed = op.feed(robot, STREAMS)
            try:
                with LiveServer(args.host, args.port, f"gaitd {robot}") as server:
                    print(f"gaitd foxglove: robot {robot!r} on ws://{args.host}:{server.port}",
                          file=sys.stderr, flush=True)
                    serve(feed.poll, LiveTranslator(urdf_chain), server,
                          chain_urdf(urdf_chain), lambda: not stopping)
            finally:
                feed.close()
    except (ConfigError, ValueError) as err:
        print(f"gaitd foxglove: {err}", file=sys.stderr)
        return EXIT_USAGE
    except LinkError as err:
        print(f"gaitd foxglove: {err}", file=sys.stderr)
        return exit_code(err)
    except KeyboardInterrupt:
        pass
    return 0


def _description(config: Path | None, robot: str) -> RobotDescription:
    if config is not None:
        return load_description(config)
    if robot not in SHIPPED_ROBOTS:
        raise ValueError(f"robot {robot!r} is not a shipped robot ({', '.join(SHIPPED_ROBOTS)}): "
                         "give its description with --config FILE")
    return load_description(shipped_description_path(robot))


def _stop_on_sigterm() -> list[int]:
    """A list that SIGTERM appends to (truthy once the server should stop)."""
    stopping: list[int] = []

    def handle(signum: int, _frame: FrameType | None) -> None:
        stopping.append(signum)

    signal.signal(signal.SIGTERM, handle)
    return stopping
