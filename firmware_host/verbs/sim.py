"""``gaitd sim``: the service on a simulated robot, over the same drivers and transports."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

from drivers.errors import DeviceError
from firmware_host.app import gaits_of
from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    shipped_description_path,
)
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError
from firmware_host.description.suggest import unknown_choice
from firmware_host.extras import MissingExtraError, require
from firmware_host.link.cliargs import add_robot_link_arguments, robot_link_overrides
from firmware_host.link.config import LinkConfig
from firmware_host.link.errors import LinkConfigError, LinkError
from firmware_host.modes import Mode
from firmware_host.runner import Travel, open_links, print_summary, run_service
from firmware_host.service import Service, walk_when_standing
from firmware_host.simulation import PlantKind, SimulatedRobot, SimulationError
from sim_stub.terrain import TERRAINS
from sim_stub.twin.ground import GROUNDS

DEFAULT_DURATION_S = 12.0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="run the service on a simulated robot (default: hexapod, tripod gait)",
        description=(
            "Run the gaitd service - the same loop, state machine, safety, Zenoh link, "
            "sd_notify and signal handling as 'gaitd run' - on simulated hardware: "
            "LX-224HV servos on pseudo-terminals, MIT motors behind a socketcand server "
            "on 127.0.0.1, a simulated IMU and a kinematic body (or, with --physics, the "
            "MuJoCo twin: the servo positions drive its actuators and the IMU reads its "
            "trunk). It stands up, walks in "
            "the chosen gait and, after --duration seconds (or Ctrl-C / SIGTERM), stops, "
            "rests, unloads and prints a summary, with the distance the body made over the "
            "ground (a straight line from where it started) and whether it fell (physics: "
            "trunk tilted past 60 degrees or below 45% of its stand height; the kinematic "
            "body cannot fall). A recording's /tf carries the simulated body's true pose. "
            "While it runs, 'gaitd cmd' and 'gaitd watch' reach it on tcp/127.0.0.1:7447."
        ),
    )
    parser.add_argument(
        "--robot",
        choices=SHIPPED_ROBOTS,
        default="hexapod",
        help="shipped robot description to simulate (default hexapod)",
    )
    parser.add_argument(
        "--config", metavar="FILE", help="simulate this robot description instead of a shipped one"
    )
    parser.add_argument("--gait", help="gait to walk in (default: the description's)")
    parser.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION_S,
        metavar="S",
        help=f"seconds before the walk-down (default {DEFAULT_DURATION_S:g})",
    )
    parser.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="control rate, overriding the description's robot.rate_hz",
    )
    parser.add_argument(
        "--terrain",
        choices=sorted({*TERRAINS, *GROUNDS}),
        default="flat",
        help="ground the body walks on: flat, the paper's slope device, or (with --physics) "
        "rough ground",
    )
    parser.add_argument(
        "--physics",
        action="store_true",
        help="simulate the body with the MuJoCo physics twin instead of the kinematic plant",
    )
    parser.add_argument(
        "--record", metavar="FILE", help="record every tick to this MCAP file (or directory)"
    )
    parser.add_argument(
        "--no-network",
        action="store_true",
        help="do not open the Zenoh link (no commands, no telemetry)",
    )
    add_robot_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except KeyboardInterrupt:  # Ctrl-C outside the service loop: starting up or closing
        print("gaitd sim: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    try:
        description, gait = _checked(args)
    except (ConfigError, ValueError, MissingExtraError) as err:
        print(f"gaitd sim: {err}", file=sys.stderr)
        return 2
    try:
        links = open_links(
            description,
            network=not args.no_network,
            overrides=robot_link_overrides(args),
            record=args.record,
        )
    except LinkConfigError as err:
        print(f"gaitd sim: {err}", file=sys.stderr)
        return 2
    except (LinkError, OSError, ValueError) as err:
        print(f"gaitd sim: {err}", file=sys.stderr)
        return 1
    try:
        plant: PlantKind = "mujoco" if args.physics else "kinematic"
        with SimulatedRobot(description, terrain=args.terrain, plant=plant) as robot:
            truth = robot.ground_truth
            print(
                f"gaitd sim: {description.robot_id} at {description.rate_hz:g} Hz, "
                f"gait {gait}, {args.duration:g} s on {args.terrain} ground, {plant} body, "
                f"devices at {robot.device_priority}",
                file=sys.stderr,
            )
            if robot.device_priority == "normal":
                print(
                    "gaitd sim: warning: real-time and raised priorities were refused; on a "
                    "busy host the simulated devices may be starved and the robot e-stop "
                    "(grant CAP_SYS_NICE, or raise the rtprio limit)",
                    file=sys.stderr,
                )
            walk = walk_when_standing(gait)

            def script(service: Service) -> None:
                walk(service)
                if service.mode in (Mode.REST, Mode.UNLOADED):  # lowering itself on purpose
                    truth.stop_watching_for_falls()

            summary = run_service(
                robot.description,
                links,
                duration=args.duration,
                script=script,
                device_pids=robot.device_pids,
                pose_source=truth,
            )
            travel = Travel(truth.distance, truth.fell,
                            tuple(length for _, length in robot.request("stalls")))
    except (SimulationError, DeviceError) as err:
        print(f"gaitd sim: {err}", file=sys.stderr)
        return 1
    finally:
        links.close()
    print_summary(summary, travel=travel)
    return 0 if not summary.faults else 1


def _checked(args: argparse.Namespace) -> tuple[RobotDescription, str]:
    """The description to simulate and the gait to walk, every argument checked before
    a device is opened (ConfigError, ValueError, MissingExtraError: exit 2)."""
    path = args.config or shipped_description_path(args.robot)
    description = load_description(path)
    if args.rate is not None:
        if not 1.0 <= args.rate <= 2000.0:
            raise ConfigError(str(path), "--rate", f"{args.rate:g} is outside [1, 2000] Hz")
        description = replace(description, rate_hz=args.rate)
    gaits = tuple(gaits_of(description))  # checks the default gait and [feedback.*] too
    gait = args.gait or description.default_gait
    if gait not in gaits:
        raise ValueError(f"--gait: {unknown_choice('gait', gait, gaits)}")
    if not args.duration > 0:
        raise ValueError(f"--duration: {args.duration:g} is not a positive number of seconds")
    if args.terrain not in TERRAINS and not args.physics:
        raise ValueError(f"--terrain {args.terrain} needs --physics")
    if args.physics:
        require("mujoco", needed_for="gaitd sim --physics")
    if not args.no_network:
        LinkConfig.from_description(
            description.zenoh, description.robot_id, robot_link_overrides(args), Path(path)
        )
    if args.record is not None:
        check_record_target(args.record)
    return description, gait


def check_record_target(target: str) -> None:
    """Raise ValueError unless the recorder could write to ``target`` (a ``.mcap`` file it
    creates, with its missing folders, or a folder): the recorder process would otherwise
    only say so once the robot walks, and the run would go unrecorded."""
    path = Path(target)
    if path.suffix == ".mcap" and path.is_dir():
        raise ValueError(f"--record: {target} is a directory, not a .mcap file")
    folder = path.parent if path.suffix == ".mcap" else path
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"--record: cannot write under {folder} (not a writable folder)")
