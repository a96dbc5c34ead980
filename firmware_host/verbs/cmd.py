"""``gaitd cmd VERB [ARGS]``: send one command to a robot over Zenoh and print its reply.

Exit status (issue 6, "Operator side"): 0 on ACK, 1 when the robot refused the command,
2 on bad arguments, 3 when no robot answered in time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from firmware_host.link.cliargs import (
    EXIT_REFUSED,
    EXIT_USAGE,
    add_operator_arguments,
    choose_robot,
    exit_code,
    operator_config,
)
from firmware_host.link.commands import VERBS, verb_fields
from firmware_host.link.errors import CommandTimeoutError, LinkError
from firmware_host.link.keys import check_segment
from firmware_host.link.operator import OperatorLink


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "cmd",
        help="send a command to a robot (gait, speed, walk, stop, estop ...)",
        description=(
            "Send one command to a robot over Zenoh and print the robot's JSON reply. "
            f"Verbs: {', '.join(sorted(VERBS))}. Arguments are key=value pairs (values "
            "read as JSON when they parse, else as text) and/or --json; a verb with one "
            "field also takes the bare value: 'gaitd cmd gait trot', 'gaitd cmd speed 0.8', "
            "'gaitd cmd walk lease=2'. Exit status: 0 ACK, 1 refused, 2 usage, 3 no reply."
        ),
    )
    parser.add_argument("verb", metavar="VERB", help="command verb, e.g. gait, speed, stop")
    parser.add_argument("args", metavar="ARGS", nargs="*", help="key=value arguments")
    parser.add_argument("--json", metavar="OBJECT", help="arguments as one JSON object")
    parser.add_argument("--hold", action="store_true",
                        help="with 'walk lease=S': keep renewing the lease until Ctrl-C, then "
                             "send stop; if this process dies the robot stops by itself")
    add_operator_arguments(parser, timeout=2.0)
    parser.set_defaults(func=run)


def build_arguments(verb: str, items: list[str], json_text: str | None) -> dict[str, Any]:
    """The JSON object sent for ``verb`` from ``key=value`` items and ``--json``.

    Raises ``ValueError`` with a message naming the offending item.
    """
    args: dict[str, Any] = {}
    if json_text is not None:
        try:
            document = json.loads(json_text)
        except ValueError as err:
            raise ValueError(f"--json is not valid JSON: {err}") from err
        if not isinstance(document, dict):
            raise ValueError('--json must be a JSON object, e.g. {"speed": 0.8}')
        args.update(document)
    fields = verb_fields(verb)
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            if len(fields) != 1:
                raise ValueError(f"argument {item!r} must be key=value")
            name, text = fields[0], item
        if not name:
            raise ValueError(f"argument {item!r} has no key before '='")
        if name in args:
            raise ValueError(f"field {name!r} is given twice")
        args[name] = _value(text)
    return args


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def run(args: argparse.Namespace) -> int:
    try:
        check_segment(args.verb, "verb")
        payload = build_arguments(args.verb, args.args, args.json)
        if args.hold and not (args.verb == "walk" and "lease" in payload):
            raise ValueError("--hold needs a walk with a lease, e.g. 'walk lease=1 --hold'")
    except ValueError as err:
        print(f"gaitd cmd: {err}", file=sys.stderr)
        return EXIT_USAGE
    try:
        with OperatorLink.open(operator_config(args)) as op:
            robot = choose_robot(op, args.robot, args.timeout)
            code = _send(op, robot, args.verb, payload, args.timeout)
            if code == 0 and args.hold:
                code = _hold(op, robot, float(payload["lease"]), args.timeout)
            return code
    except LinkError as err:
        print(f"gaitd cmd: {err}", file=sys.stderr)
        return exit_code(err)


def _send(op: OperatorLink, robot: str, verb: str, payload: dict[str, Any],
          timeout: float) -> int:
    """Send one command, print the reply; the exit code."""
    try:
        reply = op.command(robot, verb, payload, timeout)
    except CommandTimeoutError:
        alive = op.alive(min(timeout, 1.0))
        if robot in alive:
            raise
        others = ", ".join(alive) or "none"
        raise CommandTimeoutError(
            f"robot {robot!r} is not alive on the network (alive: {others})"
        ) from None
    print(json.dumps(reply.body), flush=True)
    if reply.answers > 1:
        print(f"gaitd cmd: warning: {reply.answers} robots answered as {robot!r}; "
              "robot ids must be unique", file=sys.stderr)
    if not reply.ok:
        print(f"gaitd cmd: {robot} refused {verb!r}: {reply.error}", file=sys.stderr)
        return EXIT_REFUSED
    return 0


def _hold(op: OperatorLink, robot: str, lease: float, timeout: float) -> int:
    """Renew the walking lease (s) three times per lease until Ctrl-C, then send stop.

    If this process dies or loses the network instead, the renewals stop and the robot
    stops and stands by itself when the lease runs out (issue 6, "Dead-man").
    """
    print(f"gaitd cmd: holding {robot}'s walking lease ({lease:g} s); Ctrl-C stops it",
          file=sys.stderr, flush=True)
    try:
        while True:
            time.sleep(lease / 3)
            reply = op.command(robot, "renew", {}, min(timeout, lease / 3))
            if not reply.ok:
                print(f"gaitd cmd: {robot} refused the renewal: {reply.error}", file=sys.stderr)
                return EXIT_REFUSED
    except KeyboardInterrupt:
        return _send(op, robot, "stop", {}, timeout)
