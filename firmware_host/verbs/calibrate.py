"""``gaitd calibrate amplitudes``: joint amplitudes from leg geometry (§3.5, Eq. 7–10)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from calibration.amplitude import LegModel, design, leg_model, stride
from controllers.gaits import GaitPreset, gaits_for
from firmware_host.app import layout_of
from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    shipped_description_path,
)
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="calibration helpers (amplitudes from leg geometry)",
        description="Calibration helpers that need no hardware.",
    )
    tasks = parser.add_subparsers(dest="task", metavar="TASK", required=True)
    amps = tasks.add_parser(
        "amplitudes",
        help="thigh and knee amplitudes of each gait from the leg geometry (Eq. 7-10)",
        description=(
            "For every gait of a robot description print what its amplitudes mean for the "
            "leg (the twin's leg geometry, sim_stub/geometry.py): the thigh amplitude A_h, "
            "the stride S it gives at the gait's duty factor (Eq. 8; Eq. 7 for duty 1/2) "
            "and the speed S*f, and the foot clearance H of its knee amplitude A_k (Eq. 9). "
            "With --step-length and --clearance, also the amplitudes that give that stride "
            "and clearance (Eq. 8 and 10), in joint radians and in the description's CPG "
            "units (radians / joint scale). Exit 2 on a bad description or request."
        ),
    )
    source = amps.add_mutually_exclusive_group()
    source.add_argument("--robot", choices=SHIPPED_ROBOTS, default="hexapod",
                        help="shipped robot description (default hexapod)")
    source.add_argument("--config", type=Path, metavar="FILE", help="robot description (TOML)")
    amps.add_argument("--step-length", type=float, metavar="M",
                      help="stride S to design for [m per gait cycle]")
    amps.add_argument("--clearance", type=float, metavar="M",
                      help="foot clearance H at mid-swing to design for [m]")
    amps.set_defaults(func=run)


def _scales(d: RobotDescription) -> tuple[float, float, float]:
    """One joint scale per role (thigh, knee, ankle) [rad per CPG unit]."""
    out = []
    for role in ("thigh", "knee", "ankle"):
        values = {j.scale for j in d.joints if j.role == role}
        if len(values) > 1:
            raise ValueError(f"{role} joints have different scales {sorted(values)}; the "
                             f"amplitude design needs one per role")
        out.append(values.pop() if values else 1.0)
    return out[0], out[1], out[2]


def _model(d: RobotDescription, preset: GaitPreset) -> LegModel:
    ratio = preset.ankle / preset.knee if d.kind == "hexapod" and preset.knee > 0 else 0.0
    return leg_model(d.kind, ankle_ratio=ratio, body=d.body)


def render(d: RobotDescription, step_length: float | None, clearance: float | None) -> str:
    """The tables ``gaitd calibrate amplitudes`` prints."""
    scales = _scales(d)
    gaits = gaits_for(layout_of(d))
    lever = leg_model(d.kind, body=d.body).lever_arm
    axis = "yaw (L = reach)" if d.kind == "hexapod" else "pitch (L = depth)"
    lines = [
        f"{d.robot_id} ({d.kind}, {d.source}): thigh axis {axis}, L = {lever:.4f} m; "
        f"scales thigh {scales[0]:g}, knee {scales[1]:g}, ankle {scales[2]:g} rad/CPG unit",
        "",
        "gait            duty  f [Hz]  R [CPG]  A_h [rad]  S [m]   S*f [m/s]  A_k [rad]  H [m]",
    ]
    for name, p in gaits.items():
        a_h = p.thigh * scales[0]
        s = stride(a_h, p.duty, lever)
        h = _model(d, p).clearance(p.knee * scales[1])
        lines.append(f"{name:<15} {p.duty:4.2f}  {p.frequency_hz:6.3f}  {p.thigh:7.3f}  "
                     f"{a_h:9.4f}  {s:6.4f}  {s * p.frequency_hz:9.4f}  "
                     f"{p.knee * scales[1]:9.4f}  {h:6.4f}")
    if step_length is None or clearance is None:
        return "\n".join(lines)
    lines += ["", f"designed for S = {step_length:g} m, H = {clearance:g} m (Eq. 8, Eq. 10):",
              "gait            duty  A_h [rad]  R [CPG]  A_k [rad]  knee [CPG]  "
              "A_a [rad]  ankle [CPG]"]
    for name, p in gaits.items():
        try:
            x = design(_model(d, p), step_length, clearance, p.duty, scales=scales)
        except ValueError as err:
            lines.append(f"{name:<15} {p.duty:4.2f}  cannot: {err}")
            continue
        lines.append(f"{name:<15} {p.duty:4.2f}  {x.thigh:9.4f}  {x.thigh_cpg:7.3f}  "
                     f"{x.knee:9.4f}  {x.knee_cpg:10.4f}  {x.ankle:9.4f}  {x.ankle_cpg:11.4f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if (args.step_length is None) != (args.clearance is None):
        print("gaitd calibrate amplitudes: give --step-length and --clearance together",
              file=sys.stderr)
        return 2
    for name in ("step_length", "clearance"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0.0):
            print(f"gaitd calibrate amplitudes: --{name.replace('_', '-')} must be a positive "
                  f"number of metres, got {value}", file=sys.stderr)
            return 2
    try:
        description = load_description(args.config or shipped_description_path(args.robot))
        print(render(description, args.step_length, args.clearance))
    except (ConfigError, ValueError) as err:
        print(f"gaitd calibrate amplitudes: {err}", file=sys.stderr)
        return 2
    return 0
