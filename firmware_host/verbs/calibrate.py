"""``gaitd calibrate amplitudes``: joint amplitudes from leg geometry (§3.5, Eq. 7–10).

With ``--out`` the design for one gait is written, as ``gaitd tune`` writes its gains,
into a copy of the description: the gait presets' CPG amplitudes are the paper's, so what
the description can change is each role's joint ``scale`` (rad per CPG unit, docs/design.md
§3), set so that the preset's amplitudes give the designed joint amplitudes.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from calibration.amplitude import LegModel, design, leg_model, stride
from controllers.gaits import GaitPreset, gaits_for
from firmware_host.app import build_locomotion, layout_of
from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    parse_description,
    shipped_description_path,
)
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError
from firmware_host.description.suggest import unknown_choice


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
            "units (radians / joint scale). With --gait and --out, write a copy of the "
            "description whose thigh, knee and ankle joint scales make that gait's preset "
            "amplitudes the designed ones (every gait's amplitudes scale with them). Exit 2 on "
            "a bad description or request, or a design the leg cannot make."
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
    amps.add_argument("--gait", help="design for this gait only (needed by --out)")
    amps.add_argument("--out", type=Path, metavar="FILE",
                      help="write a copy of the description with the joint scales of the "
                           "design for --gait")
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


def render(d: RobotDescription, step_length: float | None, clearance: float | None,
           only: str | None = None) -> tuple[str, dict[str, str]]:
    """The tables ``gaitd calibrate amplitudes`` prints (the gait ``only``, or every one),
    and why the design cannot be made, by gait."""
    scales = _scales(d)
    gaits = {n: p for n, p in gaits_for(layout_of(d)).items() if only in (None, n)}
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
    impossible: dict[str, str] = {}
    if step_length is None or clearance is None:
        return "\n".join(lines), impossible
    lines += ["", f"designed for S = {step_length:g} m, H = {clearance:g} m (Eq. 8, Eq. 10):",
              "gait            duty  A_h [rad]  R [CPG]  A_k [rad]  knee [CPG]  "
              "A_a [rad]  ankle [CPG]"]
    for name, p in gaits.items():
        try:
            x = design(_model(d, p), step_length, clearance, p.duty, scales=scales)
        except ValueError as err:
            impossible[name] = str(err)
            lines.append(f"{name:<15} {p.duty:4.2f}  cannot: {err}")
            continue
        lines.append(f"{name:<15} {p.duty:4.2f}  {x.thigh:9.4f}  {x.thigh_cpg:7.3f}  "
                     f"{x.knee:9.4f}  {x.knee_cpg:10.4f}  {x.ankle:9.4f}  {x.ankle_cpg:11.4f}")
    return "\n".join(lines), impossible


def designed_scales(d: RobotDescription, gait: str, step_length: float,
                    clearance: float) -> dict[str, float]:
    """Joint scale per role [rad per CPG unit] that makes ``gait``'s preset amplitudes the
    design for stride ``step_length`` and clearance ``clearance`` [m] (Eq. 8, Eq. 10);
    ValueError if the leg cannot make it."""
    preset = gaits_for(layout_of(d))[gait]
    x = design(_model(d, preset), step_length, clearance, preset.duty)
    scales = {"thigh": x.thigh / preset.thigh, "knee": x.knee / preset.knee}
    if any(j.role == "ankle" for j in d.joints) and preset.ankle > 0:
        scales["ankle"] = x.ankle / preset.ankle
    return scales


def with_scales(text: str, scales: dict[str, float]) -> str:
    """``text`` (a TOML description) with ``scale`` of every ``[[joints]]`` table whose
    ``role`` is in ``scales`` set (replaced, or added after its ``role`` line), comments and
    everything else kept."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.strip() == "[[joints]]"]
    ends = [*starts[1:], len(lines)]
    edits: list[tuple[int, bool, str]] = []  # (line, replace it?, new line)
    for start, end in zip(starts, ends, strict=True):
        block = range(start + 1, end)
        table_end = next((i for i in block if lines[i].lstrip().startswith("[")), end)
        keys = {_key(lines[i]): i for i in range(start + 1, table_end) if _key(lines[i])}
        role = _string(lines[keys["role"]]) if "role" in keys else None
        if role not in scales:
            continue
        new = f"scale = {scales[role]:.6g}"
        edits.append((keys["scale"], True, new) if "scale" in keys
                     else (keys["role"] + 1, False, new))
    for index, replace_it, new in sorted(edits, reverse=True):
        lines[index:index + replace_it] = [new]
    return "\n".join(lines) + "\n"


def _key(line: str) -> str:
    name, sep, _ = line.partition("=")
    return name.strip() if sep and not line.lstrip().startswith("#") else ""


def _string(line: str) -> str:
    return line.partition("=")[2].split("#", 1)[0].strip().strip('"')


def _write(d: RobotDescription, args: argparse.Namespace) -> int:
    scales = designed_scales(d, args.gait, args.step_length, args.clearance)
    text = with_scales(d.text, scales)
    copy = parse_description(text, str(args.out))
    build_locomotion(copy)
    landed: dict[str, float] = {j.role: j.scale for j in copy.joints if j.role in scales}
    if any(not math.isclose(landed[r], v, rel_tol=1e-5) for r, v in scales.items()):
        raise ConfigError(str(args.out), "joints", "the scales did not land in the copy "
                          "(joint tables written inline?)")
    args.out.write_text(text, encoding="utf-8")
    shown = ", ".join(f"{role} {value:.6g}" for role, value in scales.items())
    print(f"\n{args.gait}: joint scales {shown} rad/CPG unit written to {args.out}")
    return 0


def _request_problem(args: argparse.Namespace) -> str | None:
    if (args.step_length is None) != (args.clearance is None):
        return "give --step-length and --clearance together"
    for name in ("step_length", "clearance"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0.0):
            return (f"--{name.replace('_', '-')} must be a positive number of metres, "
                    f"got {value}")
    if args.out is not None and (args.gait is None or args.step_length is None):
        return "--out needs --gait, --step-length and --clearance"
    if args.out is not None and not args.out.parent.is_dir():
        return f"no directory {args.out.parent} for --out"
    return None


def run(args: argparse.Namespace) -> int:
    problem = _request_problem(args)
    if problem:
        print(f"gaitd calibrate amplitudes: {problem}", file=sys.stderr)
        return 2
    try:
        description = load_description(args.config or shipped_description_path(args.robot))
        gaits = gaits_for(layout_of(description))
        if args.gait is not None and args.gait not in gaits:
            raise ValueError(f"--gait: {unknown_choice('gait', args.gait, gaits)}")
        text, impossible = render(description, args.step_length, args.clearance, args.gait)
        print(text)
        if impossible:
            names = ", ".join(impossible)
            raise ValueError(f"S = {args.step_length:g} m, H = {args.clearance:g} m cannot be "
                             f"made by {names}: {next(iter(impossible.values()))}")
        if args.out is not None:
            return _write(description, args)
    except (ConfigError, ValueError) as err:
        print(f"gaitd calibrate amplitudes: {err}", file=sys.stderr)
        return 2
    return 0
