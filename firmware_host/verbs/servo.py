"""``gaitd servo``: bring-up tools for LX-224HV bus servos (issue 3).

``scan`` · ``read`` · ``set-id`` · ``move`` · ``load`` / ``unload`` · ``offset`` · ``limits``
talk to one port (``--port``: device path or pyserial URL) through
``drivers.lx224.bringup``; ``sim`` serves simulated servos a person can point them at.
Output is for a person, or with ``--json`` one JSON object of one shape for every tool,
failures included: ``{"ok": bool, "tool": "scan", "port": URL, "result": {...}}``, or
``{"ok": false, "tool", "port", "error": "what went wrong"}``. ``scan`` and ``read --all``
show their progress over the IDs on stderr. Nothing is written to a servo unless the
tool's arguments ask for it. Exit codes: 0 done, 1 a servo did not answer, the
answer was garbled (duplicate ID) or a write did not verify, 2 bad arguments or no port.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any, TextIO

from drivers.errors import (
    DeviceInitError,
    DeviceIOError,
    DeviceNotAvailableError,
    DeviceTimeoutError,
)
from drivers.lx224 import bringup
from drivers.lx224.link import DEFAULT_TIMEOUT_S, LX224Link
from drivers.lx224.protocol import POSITION_MAX, UNIT_DEG, deg_to_units, units_to_deg
from drivers.lx224.wire import MAX_SERVO_ID
from firmware_host.verbs import servo_sim

Result = tuple[dict[str, Any], str]  # the JSON result ("ok": False if it failed), the text
Tool = Callable[[LX224Link, argparse.Namespace], Result]
PROGRESS_EVERY = 16  # IDs between progress lines when stderr is not a terminal


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "servo",
        help="bring up LX-224HV bus servos: scan, read, set IDs, move, offsets, limits",
        description=(
            "Bring-up tools for LX-224HV serial bus servos on one port (a device path such "
            "as /dev/ttyUSB0, or a pyserial URL). Only 'set-id', 'move', 'load', 'unload', "
            "'offset --adjust/--commit' and 'limits --angle/--vin/--temp' write to a servo; "
            "saved settings are read back to verify them. 'gaitd servo sim' serves "
            "simulated servos to try the tools on."
        ),
    )
    tools = parser.add_subparsers(dest="tool", metavar="TOOL", required=True)
    port = argparse.ArgumentParser(add_help=False)
    port.add_argument("--port", required=True, help="device path or pyserial URL of the bus")
    port.add_argument("--baud", type=int, default=115200, help="bit/s (default 115200)")
    port.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for each reply (default {DEFAULT_TIMEOUT_S:g})",
    )
    port.add_argument("--json", action="store_true", help="print one JSON object")
    one = argparse.ArgumentParser(add_help=False)
    one.add_argument("--id", type=_servo_id, required=True, metavar="N", help="servo ID 0-253")

    def tool(name: str, func: Tool, text: str, *parents: argparse.ArgumentParser) -> Any:
        sub = tools.add_parser(name, parents=[port, *parents], help=text, description=text)
        sub.set_defaults(func=_runner(func))
        return sub

    scan = tool("scan", _scan, "list the servo IDs that answer on the port (reads only)")
    scan.add_argument(
        "--ids",
        type=_id_list,
        default=range(MAX_SERVO_ID + 1),
        metavar="LIST",
        help="IDs to try, e.g. 1-18,20 (default 0-253)",
    )
    read = tool("read", _read, "show position, voltage, temperature, mode, limits, offset")
    who = read.add_mutually_exclusive_group(required=True)
    who.add_argument("--id", type=_servo_id, metavar="N", help="one servo")
    who.add_argument("--all", action="store_true", help="every servo a scan finds")
    read.add_argument(
        "--ids",
        type=_id_list,
        default=range(MAX_SERVO_ID + 1),
        metavar="LIST",
        help="IDs --all scans (default 0-253)",
    )
    set_id = tool("set-id", _set_id, "renumber one servo, verified by reading it back")
    set_id.add_argument(
        "--id",
        type=_servo_id,
        metavar="OLD",
        help="its current ID (default: the only servo on the bus)",
    )
    set_id.add_argument("--new-id", type=_servo_id, required=True, metavar="NEW")
    move = tool("move", _move, "move one servo (loads it)", one)
    to = move.add_mutually_exclusive_group(required=True)
    to.add_argument("--position", type=int, metavar="UNITS", help="0-1000 (500 = centre)")
    to.add_argument("--degrees", type=float, metavar="DEG", help="-120..120 from the centre")
    move.add_argument(
        "--time", type=int, default=1000, metavar="MS", help="move time in ms (default 1000)"
    )
    tool("load", _load, "torque on (the servo holds its position)", one)
    tool("unload", _unload, "torque off (the servo goes limp)", one)
    offset = tool("offset", _offset, "show, adjust (RAM) and commit (EEPROM) the offset", one)
    offset.add_argument(
        "--adjust",
        type=int,
        metavar="UNITS",
        help=f"set the offset, -125..125 units of {UNIT_DEG}° (not saved)",
    )
    offset.add_argument("--commit", action="store_true", help="save the current offset")
    limits = tool("limits", _limits, "show or save angle, voltage and temperature limits", one)
    limits.add_argument(
        "--angle",
        type=int,
        nargs=2,
        metavar=("MIN", "MAX"),
        help="angle limits in position units 0-1000",
    )
    limits.add_argument(
        "--vin",
        type=int,
        nargs=2,
        metavar=("MIN_MV", "MAX_MV"),
        help="supply limits in mV (factory: 4500 14000)",
    )
    limits.add_argument("--temp", type=int, metavar="MAX_C", help="over-temperature limit °C")
    servo_sim.register(tools)


def _runner(tool: Tool) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        name = f"gaitd servo {args.tool}"
        try:
            with LX224Link(args.port, baud=args.baud, timeout=args.timeout) as link:
                payload, text = tool(link, args)
        except DeviceNotAvailableError as err:
            return _failed(args, name, str(err), 2)
        except ValueError as err:
            return _failed(args, name, f"{err}; nothing written", 2)
        except (DeviceTimeoutError, DeviceInitError, DeviceIOError) as err:
            return _failed(args, name, str(err), 1)
        ok = bool(payload.pop("ok", True))
        if args.json:
            print(json.dumps({"ok": ok, "tool": args.tool, "port": args.port,
                              "result": payload}, ensure_ascii=False))
        else:
            print(text)
        return 0 if ok else 1

    return run


def _failed(args: argparse.Namespace, name: str, error: str, code: int) -> int:
    """Say why ``name`` failed (as JSON with --json) and return its exit code."""
    if args.json:
        print(json.dumps({"ok": False, "tool": args.tool, "port": args.port, "error": error},
                         ensure_ascii=False))
    else:
        print(f"{name}: {error}", file=sys.stderr)
    return code


def scan_ids(link: LX224Link, ids: Sequence[int], stream: TextIO) -> list[bringup.ScanEntry]:
    """:func:`bringup.scan` of ``ids``, one ID at a time, with its progress on ``stream``:
    a line redrawn in place on a terminal, else a line every :data:`PROGRESS_EVERY` IDs
    (a scan of all 254 takes ~8 s at the default timeout, most of it silence)."""
    found: list[bringup.ScanEntry] = []
    tty = stream.isatty()
    for n, servo_id in enumerate(ids, start=1):
        found += bringup.scan(link, [servo_id])
        if tty or n % PROGRESS_EVERY == 0 or n == len(ids):
            line = (f"scanning {link.url}: ID {servo_id} ({n}/{len(ids)}), "
                    f"{len(found)} answered")
            end = "\n" if not tty or n == len(ids) else ""
            stream.write(("\r\x1b[K" if tty else "") + line + end)
            stream.flush()
    return found


def _scan(link: LX224Link, args: argparse.Namespace) -> Result:
    found = scan_ids(link, args.ids, sys.stderr)
    good = [e for e in found if not e.garbled]
    garbled = [e.servo_id for e in found if e.garbled]
    lines = [f"{'ID':>3}  {'position':>8}  {'supply':>8}  {'temp':>5}"]
    lines += [
        f"{e.servo_id:>3}  {e.position:>8}  {_mv(e.vin_mv):>8}  {_c(e.temperature_c):>5}"
        for e in good
    ]
    lines += [f"{i:>3}  garbled reply: two servos share this ID?" for i in garbled]
    if not found:
        lines = [
            f"no servo answered on {link.url} (IDs {_ranges(args.ids)}): check power, "
            "wiring, baud rate, and that nothing else has the port open"
        ]
    payload = {
        "ok": bool(good) and not garbled,
        "servos": [asdict(e) for e in good],
        "duplicates": garbled,
    }
    return payload, "\n".join(lines)


def _read(link: LX224Link, args: argparse.Namespace) -> Result:
    if args.all:
        ids = [e.servo_id for e in scan_ids(link, args.ids, sys.stderr) if not e.garbled]
        if not ids:
            raise DeviceTimeoutError(f"no servo answered on {link.url} (IDs {_ranges(args.ids)})")
    else:
        ids = [args.id]
    infos = [bringup.read_info(link, i) for i in ids]
    return {"servos": [asdict(i) for i in infos]}, "\n\n".join(
        _describe(i) for i in infos
    )


def _describe(i: bringup.ServoInfo) -> str:
    mode = f"motor, speed {i.motor_speed}" if i.motor_mode else "servo"
    return "\n".join(
        [
            f"servo {i.servo_id}",
            f"  position     {i.position} units ({units_to_deg(i.position):+.1f}°)",
            f"  supply       {_mv(i.vin_mv)} (limits {i.vin_min_mv}-{i.vin_max_mv} mV)",
            f"  temperature  {i.temperature_c} °C (limit {i.temp_max_c} °C)",
            f"  mode         {mode}, {'loaded' if i.loaded else 'unloaded'}",
            f"  angle limits {i.angle_min}-{i.angle_max} units",
            f"  offset       {i.offset} units ({i.offset * UNIT_DEG:+.2f}°)",
            f"  LED          {'on' if i.led_on else 'off'}, error mask {i.led_error_mask}",
        ]
    )


def _set_id(link: LX224Link, args: argparse.Namespace) -> Result:
    old = bringup.set_id(link, args.new_id, args.id)
    text = (
        f"servo {old} is now ID {args.new_id} (read back)"
        if old != args.new_id
        else f"servo already has ID {old}; nothing written"
    )
    return {"old_id": old, "new_id": args.new_id}, text


def _move(link: LX224Link, args: argparse.Namespace) -> Result:
    position = args.position
    if position is None:
        position = round(deg_to_units(args.degrees))
        if not 0 <= position <= POSITION_MAX:
            raise ValueError(f"{args.degrees}° is outside the servo's -120..120°")
    bringup.move(link, args.id, position, args.time)
    return {"id": args.id, "position": position, "time_ms": args.time}, (
        f"servo {args.id} moving to {position} units in {args.time} ms"
    )


def _load(link: LX224Link, args: argparse.Namespace) -> Result:
    bringup.set_load(link, args.id, True)
    return {"id": args.id, "loaded": True}, f"servo {args.id} loaded (torque on)"


def _unload(link: LX224Link, args: argparse.Namespace) -> Result:
    bringup.set_load(link, args.id, False)
    return {"id": args.id, "loaded": False}, f"servo {args.id} unloaded (torque off)"


def _offset(link: LX224Link, args: argparse.Namespace) -> Result:
    notes = []
    if args.adjust is not None:
        bringup.adjust_offset(link, args.id, args.adjust)
        notes.append("adjusted")
    if args.commit:
        bringup.commit_offset(link, args.id)
        notes.append("saved")
    info = bringup.read_info(link, args.id)
    state = ", ".join(notes) or "unchanged"
    return {"id": args.id, "offset": info.offset, "saved": args.commit}, (
        f"servo {args.id} offset {info.offset} units ({info.offset * UNIT_DEG:+.2f}°), {state}"
    )


def _limits(link: LX224Link, args: argparse.Namespace) -> Result:
    if args.angle:
        bringup.write_angle_limits(link, args.id, *args.angle)
    if args.vin:
        bringup.write_vin_limits(link, args.id, *args.vin)
    if args.temp is not None:
        bringup.write_temp_limit(link, args.id, args.temp)
    i = bringup.read_info(link, args.id)
    written = bool(args.angle or args.vin or args.temp is not None)
    payload = {
        "id": args.id,
        "angle": [i.angle_min, i.angle_max],
        "vin_mv": [i.vin_min_mv, i.vin_max_mv],
        "temp_max_c": i.temp_max_c,
        "saved": written,
    }
    return payload, (
        f"servo {args.id}: angle {i.angle_min}-{i.angle_max} units, supply "
        f"{i.vin_min_mv}-{i.vin_max_mv} mV, temperature ≤ {i.temp_max_c} °C"
        + (" (saved, read back)" if written else "")
    )


def _servo_id(text: str) -> int:
    value = int(text)
    if not 0 <= value <= MAX_SERVO_ID:
        raise argparse.ArgumentTypeError(f"servo ID {value} outside 0..{MAX_SERVO_ID}")
    return value


def _id_list(text: str) -> list[int]:
    """``1-18,20`` → [1, …, 18, 20]."""
    ids: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            ids += range(_servo_id(lo), _servo_id(hi or lo) + 1)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"bad ID list {text!r} (e.g. 1-18,20)") from err
    if not ids:
        raise argparse.ArgumentTypeError(f"ID list {text!r} is empty")
    return ids


def _ranges(ids: Any) -> str:
    ids = sorted(ids)
    return f"{ids[0]}-{ids[-1]}" if len(ids) > 1 else str(ids[0])


def _mv(mv: int | None) -> str:
    return "-" if mv is None else f"{mv / 1000:.2f} V"


def _c(c: int | None) -> str:
    return "-" if c is None else f"{c} °C"
