"""MCAP JSON messages built from decoded records (docs/design.md §6; schemas in ``schemas.py``).

Times: ``t`` is seconds since the recording started (the loop's clock); an MCAP log time
is the wall-clock start of the recording plus ``t``, in nanoseconds since the Unix epoch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from firmware_host.description.kinematics import Chain
from firmware_host.recording.records import RecordLayout, TickSample

Message = dict[str, Any]


def log_time_ns(start_ns: int, t: float) -> int:
    """MCAP log time [ns since the epoch] of loop time ``t`` [s]; never before the start."""
    return start_ns + max(0, round(t * 1e9))


def timestamp(ns: int) -> dict[str, int]:
    """Foxglove ``time`` from nanoseconds since the epoch."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def quaternion(roll: float, pitch: float, yaw: float) -> dict[str, float]:
    """Unit quaternion of the intrinsic z-y'-x'' (yaw, pitch, roll) rotation [rad]."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return {
        "x": sr * cp * cy - cr * sp * sy,
        "y": cr * sp * cy + sr * cp * sy,
        "z": cr * cp * sy - sr * sp * cy,
        "w": cr * cp * cy + sr * sp * sy,
    }


def split_measured(values: Sequence[float | None], names: Sequence[str]
                   ) -> tuple[list[float], list[str]]:
    """Measured angles as Foxglove can read them (module ``schemas``: no nulls): the values
    with 0.0 where a joint has none (NaN or None), and the names of those joints."""
    numbers: list[float] = []
    missing: list[str] = []
    for name, value in zip(names, values, strict=True):
        if value is None or not math.isfinite(value):
            numbers.append(0.0)
            missing.append(name)
        else:
            numbers.append(float(value))
    return numbers, missing


def tick_message(sample: TickSample, layout: RecordLayout, mode: str, gait: str,
                 command: Mapping[str, Any]) -> Message:
    """``/tick`` (``gaitd.Tick``) for one sample and the state in force."""
    measured, not_measured = split_measured(sample.measured, layout.joint_names)
    joints: Message = {"name": layout.joint_names, "target": sample.target, "measured": measured}
    if not_measured:
        joints["not_measured"] = not_measured
    attitude: Message = {"stale": sample.stale}
    if sample.attitude is not None:
        attitude = dict(zip(("roll", "pitch", "yaw"), sample.attitude, strict=True)) | attitude
    return {
        "tick": sample.tick,
        "t": sample.t,
        "dt": sample.dt,
        "lateness_us": sample.lateness_us,
        "mode": mode,
        "gait": gait,
        "joints": joints,
        "legs": {"name": layout.leg_names, "phase": sample.phase,
                 "amplitude": sample.amplitude, "offset": sample.offset,
                 "feed": sample.feed, "support": sample.support, "duty": sample.duty},
        "attitude": attitude,
        "command": command,
    }


def frame_transform(ns: int, attitude: tuple[float, float, float],
                    position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Message:
    """``/tf`` (``foxglove.FrameTransform``): ``base_link`` in ``world``, turned by
    ``attitude`` (roll, pitch, yaw [rad]) and moved by ``position`` (x, y, z [m]). On a
    robot the attitude is the IMU's and the position zero: gaitd estimates no position."""
    x, y, z = position
    return {
        "timestamp": timestamp(ns),
        "parent_frame_id": "world",
        "child_frame_id": "base_link",
        "translation": {"x": x, "y": y, "z": z},
        "rotation": quaternion(*attitude),
    }


def joint_transforms(ns: int, chain: Chain, positions: Sequence[float]) -> list[Message]:
    """``/tf`` of every moving joint of ``chain``: its child link in its parent link at the
    joint's angle in ``positions`` (the joint vector, layout order) [rad]. With the
    world → ``base_link`` transform they place every link of the URDF
    (:mod:`firmware_host.description.urdf`), so Foxglove's 3D panel moves the legs."""
    out = []
    for joint in chain.moving:
        assert joint.index is not None
        x, y, z = joint.origin
        qx, qy, qz, qw = joint.quaternion(positions[joint.index])
        out.append({
            "timestamp": timestamp(ns),
            "parent_frame_id": joint.parent,
            "child_frame_id": joint.child,
            "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
        })
    return out


class DrawnAngles:
    """The joint angles the ``/tf`` joint frames show [rad]: each joint's last measured
    angle, its target until it has one (a joint is not measured every tick)."""

    def __init__(self, joints: int) -> None:
        self._last = [math.nan] * joints

    def update(self, measured: Sequence[float | None], target: Sequence[float]) -> list[float]:
        """Take this tick's ``measured`` (NaN or None: not measured) and ``target`` angles."""
        for i, value in enumerate(measured):
            if value is not None and math.isfinite(value):
                self._last[i] = float(value)
        return [last if math.isfinite(last) else float(t)
                for last, t in zip(self._last, target, strict=True)]


def log_message(ns: int, level: int, name: str, message: str) -> Message:
    """``/log`` (``foxglove.Log``); gaitd has no source file and line to report."""
    return {"timestamp": timestamp(ns), "level": level, "message": message, "name": name,
            "file": "", "line": 0}
