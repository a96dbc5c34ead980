"""``gaitd watch``: a live terminal view of one robot (issue 6, "Operator side").

Shows liveliness (and every time it went and came back), mode, gait, the command in
force, attitude [°], per-leg phase [°] and support, per-joint health (temperature, supply,
missed replies) when the robot sends it, loop statistics [µs], faults and the last log
lines, every value with its unit and rounded. In an e-stop its reason comes second, right
under the header. A robot that comes back after it was gone, or whose ticks start again
below those seen (it restarted), is shown afresh and the restart counted; without
``--robot``, when the robot watched goes away and another one is the only robot alive,
the view follows that one. It reads
(docs/design.md §6 ``/tick`` field names; missing fields show as ``-``; the
fields may also sit at the top level instead of in the sub-object)::

    status           {"mode", "gait", "command": {"speed", "amplitude", "heading"},
                      "faults": [{"joint", "reason", "since" (s since the epoch)}, ...]}
    telemetry/*      {"tick", ...}: the newest tick is shown
    telemetry/imu    {"attitude": {"roll", "pitch", "yaw" (rad), "stale"}}
    telemetry/cpg    {"legs": {"name" (or "leg"): [..], "phase": [rad], "support": [bool]}}
    telemetry/loop   numbers, or one level of nested numbers, e.g. the service's
                     {"ticks", "overruns", "lateness_p50_us", "lateness_p99_us", ...}
    telemetry/health {"name": [..], "temperature_c": [..], "voltage_v": [..],
                      "missed": [..], "responding": [..]} (null where a joint cannot say)
    log              {"level", "message", "time" (s since the epoch)}
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Mapping
from typing import Any, TypeGuard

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

WATCHED_STREAMS = ("imu", "cpg", "loop", "health")
OPTIONAL_STREAMS = frozenset({"health"})  # not every robot sends it; a frame needs no wait
HEALTH_COLUMNS = 9  # joints side by side in the health table (9 fit 90 columns)
FOLLOW_LOOK_S = 1.0  # how often a watch without --robot looks for the robot that replaced it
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
            watched = Watched(op, choose_robot(op, args.robot, args.timeout),
                              follow=args.robot is None)
            try:
                return _loop(watched, args, live)
            finally:
                watched.close()
    except LinkError as err:
        print(f"gaitd watch: {err}", file=sys.stderr)
        return exit_code(err)
    except KeyboardInterrupt:
        return 0


class Watched:
    """The feed of the robot watched, renewed when it restarts or is replaced.

    A restart shows as the robot coming back alive after it was gone, or (back before
    its liveliness lapsed) as a stream's ticks starting again below those seen: the view
    starts afresh (nothing of the old run, its faults included, stays on screen) and
    counts it. With ``follow``, a robot that is gone while another one is the only robot
    alive is replaced by that one (a robot restarted under another id, say).
    """

    def __init__(self, op: OperatorLink, robot: str, *, follow: bool) -> None:
        self._op, self._follow = op, follow
        self._feed = op.feed(robot, WATCHED_STREAMS)
        self._ticks: dict[str, int] = {}  # the newest tick seen of each stream
        self._events_seen = 0  # liveliness events already looked at
        self.restarts = 0
        self.replaced: list[str] = []
        self._next_look = 0.0

    def poll(self) -> RobotView:
        view = self._feed.poll()
        new_events = [kind for kind, _ in view.events[self._events_seen:]]
        self._events_seen = len(view.events)
        came_back = "alive" in new_events and "gone" in (kind for kind, _ in view.events)
        if self._restarted(view) or came_back:
            self.restarts += 1
            self._forget(view)
            view = self._feed.poll()
        now = time.monotonic()
        if self._follow and not view.alive and view.events and now >= self._next_look:
            self._next_look = now + FOLLOW_LOOK_S
            alive = self._op.alive(FOLLOW_LOOK_S / 4)
            if len(alive) == 1 and alive[0] != view.robot:
                self.replaced.append(view.robot)
                self._renew(alive[0])
                view = self._feed.poll()
        return view

    def _restarted(self, view: RobotView) -> bool:
        """Whether a stream's newest tick is below the one seen before (and note them)."""
        went_back = False
        for stream, payload in view.telemetry.items():
            tick = payload.get("tick")
            if isinstance(tick, int) and not isinstance(tick, bool):
                went_back |= tick < self._ticks.get(stream, -1)
                self._ticks[stream] = tick
        return went_back

    def _forget(self, view: RobotView) -> None:
        """Drop what the robot's previous run sent (its liveliness history stays)."""
        view.status = None
        view.telemetry.clear()
        view.log.clear()
        self._ticks = {}

    def _renew(self, robot: str) -> None:
        """A fresh feed of ``robot``: nothing of what was shown stays."""
        self._feed.close()
        self._feed = self._op.feed(robot, WATCHED_STREAMS)
        self._ticks = {}
        self._events_seen = 0

    def close(self) -> None:
        self._feed.close()


def _newest_tick(view: RobotView) -> int | None:
    """The highest tick among the streams' newest samples (None before any)."""
    ticks = [t["tick"] for t in view.telemetry.values()
             if isinstance(t.get("tick"), int) and not isinstance(t.get("tick"), bool)]
    return max(ticks) if ticks else None


def _loop(watched: Watched, args: argparse.Namespace, live: bool) -> int:
    clear = live and sys.stdout.isatty()
    deadline = time.monotonic() + args.timeout
    frames = 0
    while True:
        view = watched.poll()
        if not live and not _complete(view):
            if time.monotonic() < deadline:
                time.sleep(0.02)
                continue
            if view.samples == 0 and not view.alive:
                print(f"gaitd watch: nothing from robot {view.robot!r} within "
                      f"{args.timeout:g} s", file=sys.stderr)
                return EXIT_UNREACHABLE
        text = render(view, time.monotonic(), restarts=watched.restarts,
                      replaced=tuple(watched.replaced))
        print((_CLEAR if clear else "") + text + ("" if clear else "\n"), flush=True)
        frames += 1
        if not live and frames >= args.count:
            return 0
        time.sleep(args.period)


def _complete(view: RobotView) -> bool:
    return view.status is not None and all(
        s in view.telemetry for s in WATCHED_STREAMS if s not in OPTIONAL_STREAMS)


def render(view: RobotView, now: float, *, restarts: int = 0,
           replaced: tuple[str, ...] = ()) -> str:
    """The text frame for ``view`` at ``now`` (``time.monotonic()`` s); ``restarts`` of the
    robot seen and the ids it ``replaced`` go into the header."""
    status = view.status or {}
    faults = status.get("faults")
    faults = faults if isinstance(faults, list) else []
    lines = [_header(view, status, now, restarts, replaced)]
    if status.get("mode") == "estop":
        reasons = "; ".join(_fault(f) for f in faults) or "an operator's estop"
        lines.append(f"{'E-STOP':<10}{reasons}  ('gaitd cmd clear' once it is safe)")
    command = status.get("command") or {k: status[k] for k in COMMAND_FIELDS if k in status}
    lines.append(f"{'command':<10}{_command(command)}")
    imu = view.telemetry.get("imu", {})
    attitude = imu.get("attitude", imu)
    angles = "  ".join(f"{a} {_deg(attitude.get(a))}" for a in ("roll", "pitch", "yaw"))
    stale = "  (stale)" if attitude.get("stale") else ""
    lines.append(f"{'attitude':<10}{angles}{stale}")
    lines.extend(_legs(view.telemetry.get("cpg", {})))
    lines.extend(_health(view.telemetry.get("health", {})))
    lines.append(f"{'loop':<10}{_loop_line(view.telemetry.get('loop'))}")
    if status.get("mode") != "estop":
        lines.append(f"{'faults':<10}{'; '.join(_fault(f) for f in faults) or 'none'}")
    for event in view.log:
        stamp = time.strftime("%H:%M:%S", time.localtime(event.get("time", 0)))
        lines.append(f"{'log':<10}{stamp} {event.get('level', '?'):<8}{event.get('message', '')}")
    return "\n".join(lines)


def _header(view: RobotView, status: Mapping[str, Any], now: float, restarts: int,
            replaced: tuple[str, ...]) -> str:
    gone = sum(1 for kind, _ in view.events if kind == "gone")
    state = "ALIVE" if view.alive else "GONE" if view.events else "NOT SEEN"
    if not view.alive and view.events:
        state += f" {now - view.events[-1][1]:.1f} s"
    notes = [f"went away {gone}x"] if gone else []
    if restarts:
        notes.append(f"restarted {restarts}x")
    notes += [f"was {old}" for old in replaced]
    tick = _newest_tick(view)
    return (f"{view.robot}  {state}{'  (' + ', '.join(notes) + ')' if notes else ''}  "
            f"tick {status.get('tick', '-') if tick is None else tick}  "
            f"mode {status.get('mode', '-')}  gait {status.get('gait', '-')}")


def _command(command: Mapping[str, Any]) -> str:
    """``speed 1.00x  amplitude 0.80x  heading +28.6°``: scales of the gait's frequency
    and amplitude, and the heading to hold (sent in rad)."""
    if not command:
        return "-"
    parts = []
    for name, value in command.items():
        if name == "heading":
            parts.append(f"heading {_deg(value)}")
        elif name in ("speed", "amplitude") and _is_number(value):
            parts.append(f"{name} {value:.2f}x")
        else:
            parts.append(f"{name} {_num(value, '.4g')}")
    return "  ".join(parts)


def _legs(cpg: Mapping[str, Any]) -> list[str]:
    legs = cpg.get("legs", cpg)
    names = legs.get("name") or legs.get("leg") or []
    if not names:
        return [f"{'legs':<10}-"]
    phase = legs.get("phase") or []
    support = legs.get("support") or []
    lines = [f"{'leg':<10}" + "".join(f"{n:>7}" for n in names)]
    lines.append(f"{'phase °':<10}" + "".join(
        f"{_num(math.degrees(p % (2 * math.pi)) if _is_number(p) else p, '.0f'):>7}"
        for p in phase))
    if support:
        lines.append(f"{'support':<10}" + "".join(f"{'#' if s else '.':>7}" for s in support))
    return lines


def _health(health: Mapping[str, Any]) -> list[str]:
    """Per joint: ``temp °C``, ``supply V``, ``missed`` replies since start; a joint that
    does not answer now is marked ``NO REPLY``."""
    names = health.get("name") or []
    if not names:
        return []
    columns = (("temp °C", "temperature_c", ".0f"), ("supply V", "voltage_v", ".1f"),
               ("missed", "missed", "d"))
    width = max(8, *(len(str(n)) + 1 for n in names))
    lines: list[str] = []
    for first in range(0, len(names), HEALTH_COLUMNS):  # a block per HEALTH_COLUMNS joints
        shown = range(first, min(first + HEALTH_COLUMNS, len(names)))
        lines.append(f"{'joint':<10}" + "".join(f"{names[i]:>{width}}" for i in shown))
        for label, key, spec in columns:
            values = list(health.get(key) or []) + [None] * len(names)
            lines.append(f"{label:<10}" + "".join(f"{_num(values[i], spec):>{width}}"
                                                  for i in shown))
    answering = list(health.get("responding") or [])
    silent = [str(n) for n, ok in zip(names, answering, strict=False) if ok is False]
    if silent:
        lines.append(f"{'NO REPLY':<10}{', '.join(silent)}")
    return lines


_LOOP_UNITS = (("ticks", "ticks", "d", ""), ("overruns", "overruns", "d", ""),
               ("skipped", "skipped", "d", ""), ("lateness_p50_us", "late p50", ".0f", " µs"),
               ("lateness_p99_us", "late p99", ".0f", " µs"),
               ("lateness_max_us", "late max", ".0f", " µs"),
               ("work_p50_us", "work p50", ".0f", " µs"), ("work_p99_us", "work p99", ".0f", " µs"),
               ("work_max_us", "work max", ".0f", " µs"),
               ("overruns_total", "overruns in all", "d", ""))


def _loop_line(loop: object) -> str:
    """The service's loop statistics of the last second with units; other keys (numbers
    or one level of nested numbers) rounded, as they come."""
    if not isinstance(loop, Mapping) or not loop:
        return "-"
    known = {key: (label, spec, unit) for key, label, spec, unit in _LOOP_UNITS}
    parts = []
    for key, value in loop.items():
        if key in ("tick", "t"):
            continue
        if key in known:
            label, spec, unit = known[key]
            parts.append(f"{label} {_num(value, spec)}{unit}")
        elif isinstance(value, Mapping):
            inner = " ".join(f"{k} {_num(v, '.4g')}" for k, v in value.items())
            parts.append(f"{key} {inner}")
        else:
            parts.append(f"{key} {_num(value, '.4g')}")
    return "  ".join(parts)


def _fault(fault: object) -> str:
    """``FL_knee: no reply for 0.104 s (since 12:03:04)``; anything else as it is."""
    if not isinstance(fault, Mapping):
        return str(fault)
    since = fault.get("since")
    when = (
        f" (since {time.strftime('%H:%M:%S', time.localtime(since))})"
        if _is_number(since) and math.isfinite(since)
        else ""
    )
    return f"{fault.get('joint', '?')}: {fault.get('reason', '?')}{when}"


def _deg(value: object) -> str:
    """An angle sent in rad, shown in degrees: ``+17.2°``."""
    return f"{math.degrees(value):+.1f}°" if _is_number(value) else _num(value, "")


def _is_number(value: object) -> TypeGuard[float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _num(value: object, spec: str) -> str:
    if not _is_number(value):
        return "-" if value is None else str(value)
    if spec == "d" and isinstance(value, float):
        spec = ".0f"
    return format(value, spec)
