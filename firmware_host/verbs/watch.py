"""``gaitd watch``: a live terminal view of one robot (issue 6, "Operator side").

Shows liveliness (and every time it went and came back), mode, gait, the command in
force, attitude, per-leg phase and support, loop statistics, faults and the last log
lines. It reads (docs/design.md §6 ``/tick`` field names; missing fields show as ``-``; the
fields may also sit at the top level instead of in the sub-object)::

    status           {"mode", "gait", "command": {"speed", "amplitude", "heading"},
                      "faults": [{"joint", "reason", "since" (s since the epoch)}, ...]}
    telemetry/*      {"tick", ...}: the newest tick is shown
    telemetry/imu    {"attitude": {"roll", "pitch", "yaw" (rad), "stale"}}
    telemetry/cpg    {"legs": {"name" (or "leg"): [..], "phase": [rad], "support": [bool]}}
    telemetry/loop   numbers, or one level of nested numbers, e.g.
                     {"rate_hz", "lateness_us": {"p50", "p99", "max"}, "overruns"}
    log              {"level", "message", "time" (s since the epoch)}
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from firmware_host.link.cliargs import (
    EXIT_UNREACHABLE,
    EXIT_USAGE,
    add_operator_arguments,
    choose_robot,
    exit_code,
    operator_config,
)
from firmware_host.link.errors import LinkError
from firmware_host.link.operator import OperatorLink, RobotView

WATCHED_STREAMS = ("imu", "cpg", "loop")
COMMAND_FIELDS = ("speed", "amplitude", "heading")
_CLEAR = "\x1b[H\x1b[J"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "watch",
        help="live terminal view of one robot (mode, gait, attitude, legs, loop, faults)",
        description=(
            "Follow one robot's status, telemetry, log and liveliness over Zenoh and redraw "
            "a text view. Keeps running across robot restarts until Ctrl-C; with --once or "
            "--count N it prints that many frames once data has arrived and exits (status 3 "
            "if nothing arrived within --timeout)."
        ),
    )
    frames = parser.add_mutually_exclusive_group()
    frames.add_argument("--once", action="store_const", const=1, dest="count",
                        help="print one frame and exit")
    frames.add_argument("--count", metavar="N", type=int, help="print N frames and exit")
    parser.add_argument("--period", metavar="S", type=float, default=0.2,
                        help="seconds between frames (default 0.2)")
    add_operator_arguments(parser, timeout=5.0)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    live = args.count is None
    if not live and args.count < 1:
        print("gaitd watch: --count must be at least 1", file=sys.stderr)
        return EXIT_USAGE
    try:
        with OperatorLink.open(operator_config(args), require_peer=not live) as op:
            robot = choose_robot(op, args.robot, args.timeout)
            feed = op.feed(robot, WATCHED_STREAMS)
            try:
                return _loop(feed.poll, args, live)
            finally:
                feed.close()
    except LinkError as err:
        print(f"gaitd watch: {err}", file=sys.stderr)
        return exit_code(err)
    except KeyboardInterrupt:
        return 0


def _loop(poll: Callable[[], RobotView], args: argparse.Namespace, live: bool) -> int:
    clear = live and sys.stdout.isatty()
    deadline = time.monotonic() + args.timeout
    frames = 0
    while True:
        view = poll()
        if not live and not _complete(view):
            if time.monotonic() < deadline:
                time.sleep(0.02)
                continue
            if view.samples == 0 and not view.alive:
                print(f"gaitd watch: nothing from robot {view.robot!r} within "
                      f"{args.timeout:g} s", file=sys.stderr)
                return EXIT_UNREACHABLE
        text = render(view, time.monotonic())
        print((_CLEAR if clear else "") + text + ("" if clear else "\n"), flush=True)
        frames += 1
        if not live and frames >= args.count:
            return 0
        time.sleep(args.period)


def _complete(view: RobotView) -> bool:
    return view.status is not None and all(s in view.telemetry for s in WATCHED_STREAMS)


def render(view: RobotView, now: float) -> str:
    """The text frame for ``view`` at ``now`` (``time.monotonic()`` s)."""
    status = view.status or {}
    lines = [_header(view, status, now)]
    command = status.get("command") or {k: status[k] for k in COMMAND_FIELDS if k in status}
    lines.append(f"{'command':<10}{_pairs(command)}")
    imu = view.telemetry.get("imu", {})
    attitude = imu.get("attitude", imu)
    angles = "  ".join(f"{a} {_num(attitude.get(a), '+.3f')}" for a in ("roll", "pitch", "yaw"))
    stale = "  (stale)" if attitude.get("stale") else ""
    lines.append(f"{'attitude':<10}{angles} rad{stale}")
    lines.extend(_legs(view.telemetry.get("cpg", {})))
    lines.append(f"{'loop':<10}{_pairs(view.telemetry.get('loop'), skip=('tick', 't'))}")
    faults = status.get("faults")
    shown = "; ".join(_fault(f) for f in faults) if isinstance(faults, list) and faults else ""
    lines.append(f"{'faults':<10}{shown or 'none'}")
    for event in view.log:
        stamp = time.strftime("%H:%M:%S", time.localtime(event.get("time", 0)))
        lines.append(f"{'log':<10}{stamp} {event.get('level', '?'):<8}{event.get('message', '')}")
    return "\n".join(lines)


def _header(view: RobotView, status: Mapping[str, Any], now: float) -> str:
    gone = sum(1 for kind, _ in view.events if kind == "gone")
    state = "ALIVE" if view.alive else "GONE" if view.events else "NOT SEEN"
    if not view.alive and view.events:
        state += f" {now - view.events[-1][1]:.1f} s"
    restarts = f"  (went away {gone}x)" if gone else ""
    ticks = [t["tick"] for t in view.telemetry.values() if isinstance(t.get("tick"), int)]
    tick = max(ticks) if ticks else status.get("tick", "-")
    return (f"{view.robot}  {state}{restarts}  tick {tick}  "
            f"mode {status.get('mode', '-')}  gait {status.get('gait', '-')}")


def _legs(cpg: Mapping[str, Any]) -> list[str]:
    legs = cpg.get("legs", cpg)
    names = legs.get("name") or legs.get("leg") or []
    if not names:
        return [f"{'legs':<10}-"]
    phase = legs.get("phase") or []
    support = legs.get("support") or []
    lines = [f"{'leg':<10}" + "".join(f"{n:>7}" for n in names)]
    lines.append(f"{'phase':<10}" + "".join(
        f"{_num(p % (2 * math.pi) if isinstance(p, int | float) else p, '.2f'):>7}"
        for p in phase))
    if support:
        lines.append(f"{'support':<10}" + "".join(f"{'#' if s else '.':>7}" for s in support))
    return lines


def _fault(fault: object) -> str:
    """``FL_knee: no reply for 0.104 s (since 12:03:04)``; anything else as it is."""
    if not isinstance(fault, Mapping):
        return str(fault)
    since = fault.get("since")
    when = (
        f" (since {time.strftime('%H:%M:%S', time.localtime(since))})"
        if isinstance(since, int | float) and not isinstance(since, bool) and math.isfinite(since)
        else ""
    )
    return f"{fault.get('joint', '?')}: {fault.get('reason', '?')}{when}"


def _pairs(values: object, skip: tuple[str, ...] = ()) -> str:
    if not isinstance(values, Mapping) or not values:
        return "-"
    parts = []
    for key, value in values.items():
        if key in skip:
            continue
        if isinstance(value, Mapping):
            inner = " ".join(f"{k} {_num(v, 'g')}" for k, v in value.items())
            parts.append(f"{key} {inner}")
        else:
            parts.append(f"{key} {_num(value, 'g')}")
    return "  ".join(parts)


def _num(value: object, spec: str) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "-" if value is None else str(value)
    return format(value, spec)
