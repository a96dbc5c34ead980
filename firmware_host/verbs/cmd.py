"""``gaitd cmd VERB [ARGS]``: send one command to a robot over Zenoh and print its reply.

The reply is one line for a person (``hexapod: ok at tick 812: mode walk, gait tetrapod,
speed 1x, amplitude 1x, heading +0.00 rad; faults: none``), or with ``--json`` the robot's
JSON reply as it is, in UTF-8.

Exit status (issue 6, "Operator side"): 0 on ACK, 1 when the robot refused the command,
2 on bad arguments, 3 when no robot answered in time.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Mapping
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
            "Send one command to a robot over Zenoh and print the robot's reply in one line "
            "(--json: its JSON reply). "
            f"Verbs: {', '.join(sorted(VERBS))}. Arguments are key=value pairs (values "
            "read as JSON when they parse, else as text) and/or --args; a verb with one "
            "field also takes the bare value: 'gaitd cmd gait trot', 'gaitd cmd speed 0.8', "
            "'gaitd cmd walk lease=2'. Exit status: 0 ACK, 1 refused, 2 usage, 3 no reply."
        ),
    )
    parser.add_argument("verb", metavar="VERB", help="command verb, e.g. gait, speed, stop")
    parser.add_argument("args", metavar="ARGS", nargs="*", help="key=value arguments")
    parser.add_argument("--args", metavar="OBJECT", dest="args_json",
                        help='arguments as one JSON object, e.g. \'{"speed": 0.8}\'')
    parser.add_argument("--json", action="store_true",
                        help="print the robot's reply as JSON instead of one line")
    parser.add_argument("--hold", action="store_true",
                        help="with 'walk lease=S': keep renewing the lease until Ctrl-C, then "
                             "send stop; if this process dies the robot stops by itself")
    add_operator_arguments(parser, timeout=2.0)
    parser.set_defaults(func=run)


def build_arguments(verb: str, items: list[str], json_text: str | None) -> dict[str, Any]:
    """The JSON object sent for ``verb`` from ``key=value`` items and ``--args``.

    Raises ``ValueError`` with a message naming the offending item.
    """
    args: dict[str, Any] = {}
    if json_text is not None:
        try:
            document = json.loads(json_text)
        except ValueError as err:
            raise ValueError(f"--args is not valid JSON: {err}") from err
        if not isinstance(document, dict):
            raise ValueError('--args must be a JSON object, e.g. {"speed": 0.8}')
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
        payload = build_arguments(args.verb, args.args, args.args_json)
        if args.hold and not (args.verb == "walk" and "lease" in payload):
            raise ValueError("--hold needs a walk with a lease, e.g. 'walk lease=1 --hold'")
    except ValueError as err:
        print(f"gaitd cmd: {err}", file=sys.stderr)
        return EXIT_USAGE
    try:
        with OperatorLink.open(operator_config(args)) as op:
            robot = choose_robot(op, args.robot, args.timeout)
            code = _send(op, robot, args.verb, payload, args.timeout, as_json=args.json)
            if code == 0 and args.hold:
                code = _hold(op, robot, float(payload["lease"]), args.timeout, args.json)
            return code
    except LinkError as err:
        print(f"gaitd cmd: {err}", file=sys.stderr)
        return exit_code(err)


def _send(op: OperatorLink, robot: str, verb: str, payload: dict[str, Any],
          timeout: float, *, as_json: bool) -> int:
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
    if as_json:
        print(json.dumps(reply.body, ensure_ascii=False), flush=True)
    elif reply.ok:
        print(f"{robot}: {ack_line(reply.body)}", flush=True)
    else:
        print(f"gaitd cmd: {robot} refused {verb!r}: {reply.error}", file=sys.stderr)
    if reply.answers > 1:
        print(f"gaitd cmd: warning: {reply.answers} robots answered as {robot!r}; "
              "robot ids must be unique", file=sys.stderr)
    return 0 if reply.ok else EXIT_REFUSED


def ack_line(body: Mapping[str, Any]) -> str:
    """``ok at tick 812: mode walk, gait tetrapod, speed 1x, amplitude 1x, heading +0.00
    rad; faults: none`` for an ACK ``{"ok", "tick", "state"}``; speed and amplitude are
    scales of the gait's frequency and amplitude, heading the yaw to hold [rad]."""
    state = body.get("state")
    state = state if isinstance(state, Mapping) else {}
    parts = [f"mode {state.get('mode', '-')}", f"gait {state.get('gait', '-')}"]
    for name, unit, spec in (("speed", "x", "g"), ("amplitude", "x", "g"),
                             ("heading", " rad", "+.2f")):
        value = state.get(name)
        if isinstance(value, int | float) and not isinstance(value, bool):
            parts.append(f"{name} {value:{spec}}{unit}")
    faults = state.get("faults") or []
    shown = "; ".join(fault_text(f) for f in faults) if isinstance(faults, list) else str(faults)
    return f"ok at tick {body.get('tick', '-')}: {', '.join(parts)}; faults: {shown or 'none'}"


def fault_text(fault: object) -> str:
    """``FL_knee: no reply for 0.104 s`` from a status fault ``{"joint", "reason", ...}``."""
    if not isinstance(fault, Mapping):
        return str(fault)
    return f"{fault.get('joint', '?')}: {fault.get('reason', '?')}"


def _hold(op: OperatorLink, robot: str, lease: float, timeout: float, as_json: bool) -> int:
    """Renew the walking lease (s) three times per lease until Ctrl-C, then send stop.

    If this process dies or loses the network instead, the renewals stop and the robot
    stops and stands by itself when the lease runs out (issue 6, "Dead-man"). Ctrl-C only
    sets a flag: a KeyboardInterrupt raised inside a Zenoh query could leave the session
    unable to send the stop.
    """
    interrupted = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda _sig, _frame: interrupted.set())
    print(f"gaitd cmd: holding {robot}'s walking lease ({lease:g} s); Ctrl-C stops it",
          file=sys.stderr, flush=True)
    try:
        while not interrupted.wait(lease / 3):
            reply = op.command(robot, "renew", {}, min(timeout, lease / 3))
            if not reply.ok:
                print(f"gaitd cmd: {robot} refused the renewal: {reply.error}", file=sys.stderr)
                return EXIT_REFUSED
    finally:
        signal.signal(signal.SIGINT, previous)
    return _send(op, robot, "stop", {}, timeout, as_json=as_json)
