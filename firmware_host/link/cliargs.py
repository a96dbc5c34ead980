"""Command-line options of the link, shared by the verbs that open it (issue 6).

``gaitd run`` and ``gaitd sim`` take :func:`add_robot_link_arguments` (``--listen``
repeatable, ``--connect``, ``--zenoh-config``, ``--id``) and hand
:func:`robot_link_overrides` to :meth:`LinkConfig.from_description`; ``gaitd cmd``,
``watch`` and ``list`` take :func:`add_operator_arguments`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from firmware_host.link.config import DEFAULT_ENDPOINT, LinkOverrides, OperatorConfig
from firmware_host.link.errors import LinkConfigError, LinkError, LinkOpenError
from firmware_host.link.keys import DEFAULT_PREFIX
from firmware_host.link.operator import OperatorLink


def add_robot_link_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the robot side's Zenoh overrides of the description's ``[zenoh]`` table."""
    group = parser.add_argument_group("Zenoh link (override the description's [zenoh] table)")
    group.add_argument("--listen", metavar="ENDPOINT", action="append", default=[],
                       help=f"listen on ENDPOINT (repeatable; default {DEFAULT_ENDPOINT})")
    group.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                       help="also dial ENDPOINT, e.g. a Zenoh router (repeatable)")
    group.add_argument("--zenoh-config", metavar="FILE", type=Path,
                       help="full Zenoh config file (TLS, user/password, access control)")
    group.add_argument("--id", metavar="ROBOT_ID", dest="robot_id",
                       help="robot id in every key, gaitd/<ROBOT_ID>/... (default: the "
                            "description's id)")


def robot_link_overrides(args: argparse.Namespace) -> LinkOverrides:
    return LinkOverrides(
        robot_id=args.robot_id,
        listen=tuple(args.listen),
        connect=tuple(args.connect),
        config_file=args.zenoh_config,
    )


def add_operator_arguments(parser: argparse.ArgumentParser, timeout: float) -> None:
    """Add ``--robot``, ``--connect``, ``--zenoh-config``, ``--prefix``, ``--timeout``."""
    group = parser.add_argument_group("Zenoh link")
    group.add_argument("--robot", metavar="ID",
                       help="robot id (default: the only robot alive on the network)")
    group.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                       help=f"dial ENDPOINT (repeatable; default {DEFAULT_ENDPOINT})")
    group.add_argument("--zenoh-config", metavar="FILE", type=Path,
                       help="full Zenoh config file, e.g. systemd/zenoh/operator-secure.json5")
    group.add_argument("--prefix", default=DEFAULT_PREFIX,
                       help=f"key prefix the robots use (default {DEFAULT_PREFIX})")
    group.add_argument("--timeout", metavar="S", type=float, default=timeout,
                       help=f"seconds to wait for the robot (default {timeout:g})")


def operator_config(args: argparse.Namespace) -> OperatorConfig:
    return OperatorConfig.from_cli(args.connect, args.zenoh_config, args.prefix)


EXIT_REFUSED = 1
"""The robot answered with an error reply."""
EXIT_USAGE = 2
"""Bad arguments or configuration (argparse uses 2 as well)."""
EXIT_UNREACHABLE = 3
"""Nobody answered: no robot reachable, not alive, or no reply in time."""


def choose_robot(op: OperatorLink, requested: str | None, timeout: float) -> str:
    """``requested`` if given (validated), else the only robot alive on the network."""
    if requested is not None:
        try:
            return op.keys(requested).robot_id
        except ValueError as err:
            raise LinkConfigError(f"--robot: {err}") from err
    robots = op.alive(timeout)
    if not robots:
        raise LinkOpenError("no robot is alive on the network (check --connect)")
    if len(robots) > 1:
        names = ", ".join(robots)
        raise LinkConfigError(f"several robots are alive ({names}); pick one with --robot")
    return robots[0]


def exit_code(err: LinkError) -> int:
    """The exit code of an operator verb that failed with ``err``."""
    return EXIT_USAGE if isinstance(err, LinkConfigError) else EXIT_UNREACHABLE
