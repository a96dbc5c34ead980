"""``gaitd list``: the robots alive on the network (their Zenoh liveliness tokens)."""

from __future__ import annotations

import argparse
import sys

from firmware_host.link.cliargs import (
    EXIT_UNREACHABLE,
    add_operator_arguments,
    exit_code,
    operator_config,
)
from firmware_host.link.errors import LinkError
from firmware_host.link.operator import OperatorLink


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "list",
        help="list the robots alive on the network",
        description=(
            "Print the id of every robot whose liveliness token <prefix>/<id>/alive is on "
            "the network, one per line. Exit status 0 if at least one is alive, 3 if none."
        ),
    )
    add_operator_arguments(parser, timeout=1.0)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        with OperatorLink.open(operator_config(args)) as op:
            robots = op.alive(args.timeout)
    except LinkError as err:
        print(f"gaitd list: {err}", file=sys.stderr)
        return exit_code(err)
    if args.robot is not None:
        robots = [r for r in robots if r == args.robot]
    for robot in robots:
        print(robot)
    if not robots:
        print("gaitd list: no robot alive", file=sys.stderr)
        return EXIT_UNREACHABLE
    return 0
