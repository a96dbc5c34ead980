"""``gaitd check-config FILE``: validate a robot description and show what it resolves to."""

from __future__ import annotations

import argparse
import sys

from controllers.gaits import gaits_for
from firmware_host.app import build_locomotion, layout_of
from firmware_host.budget import bus_budgets
from firmware_host.description.load import load_description
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "check-config",
        help="validate a robot description; print it resolved, with the bus budgets",
        description=(
            "Load FILE as gaitd would at start-up: every key is checked and any error names "
            "the file, the key and the allowed values. On success print the resolved "
            "description (defaults filled in), the gaits it can walk and, per bus, what it "
            "must carry at the control rate. Exit 0 if valid, 2 if not."
        ),
    )
    parser.add_argument("file", metavar="FILE", help="robot description (TOML)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        description = load_description(args.file)
        build_locomotion(description)
        budgets = bus_budgets(description)
    except (ConfigError, ValueError) as err:
        print(f"gaitd check-config: {err}", file=sys.stderr)
        return 2
    print(render(description))
    print("\nbus budgets:")
    for budget in budgets:
        print(f"  {budget.line}")
        if budget.warning:
            print(f"  warning: {budget.warning}")
    print(f"\n{args.file}: OK")
    return 0


def render(d: RobotDescription) -> str:
    gaits = gaits_for(layout_of(d))
    lines = [
        f"robot {d.robot_id!r} ({d.kind}), {d.rate_hz:g} Hz, default gait {d.default_gait}, "
        f"stand-up {d.standup_seconds:g} s",
        "gaits: " + ", ".join(f"{name} ({p.source})" for name, p in gaits.items()),
        "legs: " + ", ".join(f"{leg.name} ({leg.side} {leg.position})" for leg in d.legs),
        "joints:",
        "  name        role   bus    id  neutral  dir  scale    lower    upper  max rad/s",
    ]
    for j in d.joints:
        lines.append(
            f"  {j.name:<11} {j.role:<6} {j.bus:<6} {j.device_id:>2} {j.neutral:8.3f} "
            f"{j.direction:+4.0f} {j.scale:6.4f} {j.lower:8.3f} {j.upper:8.3f} "
            f"{j.max_speed:9.2f}"
        )
    lines.append("buses:")
    for b in d.buses:
        where = (
            f"{b.port} {b.baud} baud, echo {b.echo}"
            if b.type == "lx224"
            else (f"{b.interface}:{b.channel} {b.bitrate} bit/s")
        )
        lines.append(f"  {b.name}: {b.type} on {where}")
    if d.imu is None:
        lines.append("imu: none (vestibular feedback off)")
    else:
        lines.append(
            f"imu: {d.imu.protocol} on {d.imu.port} {d.imu.baud} baud, mounting "
            f"{list(d.imu.mounting)} rad, stale after {d.imu.stale_after:g} s"
        )
    for gait, g in d.feedback:
        lines.append(f"feedback {gait}: kp {g.kp:g}, kr {g.kr:g}, ky {g.ky:g}")
    f = d.faults
    lines.append(
        f"faults: estop after {f.silent_seconds_to_estop * 1e3:.0f} ms of silence "
        f"({f.silent_seconds_to_estop * d.rate_hz:.0f} ticks), estop {f.estop_action}, "
        f"warn at {f.overrun_burst} overruns/s"
    )
    rt = d.realtime
    lines.append(
        f"realtime: SCHED_FIFO {rt.priority or 'off'}, lock memory {rt.lock_memory}, "
        f"freeze gc {rt.freeze_gc}"
    )
    lines.append(f"zenoh: {dict(d.zenoh) or 'defaults (listen tcp/127.0.0.1:7447)'}")
    r = d.recording
    lines.append(
        f"recording: {'on' if r.enabled else 'off'}, {r.directory}, rotate at "
        f"{r.rotate_megabytes:g} MB or {r.rotate_minutes:g} min"
    )
    return "\n".join(lines)
