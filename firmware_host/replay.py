"""Replay a recording: re-run the controller on its inputs, or republish its telemetry.

``verify`` rebuilds the controller from the robot description stored in the file and, for
every tick on which the controller ran, feeds it the recorded ``dt``, command and attitude
(docs/design.md §1: the controller is pure, so this must reproduce it bit for bit). The recorded
target is what left the safety stage, so each replayed output goes through the same stage
from the previous recorded target before it is compared; the leg states (phase,
amplitude, offset, feed) are compared as they are. The first difference is reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.locomotion import Attitude, Command
from firmware_host.app import build_locomotion
from firmware_host.description.load import parse_description
from firmware_host.recording.reader import Recording, RecordingError
from firmware_host.safety import SafetyStage


@dataclass(frozen=True)
class Mismatch:
    tick: int
    what: str  # "joint FL_knee target" or "leg FR phase"
    recorded: float
    replayed: float

    def __str__(self) -> str:
        return (
            f"tick {self.tick}: {self.what} differs: recorded {self.recorded!r}, "
            f"replayed {self.replayed!r}"
        )


@dataclass(frozen=True)
class VerifyResult:
    ticks: int  # ticks in the file
    replayed: int  # ticks on which the controller ran and was compared
    mismatch: Mismatch | None


def verify(recording: Recording) -> VerifyResult:
    """Re-run every controller tick of ``recording``; the first difference, if any."""
    if recording.description_toml is None:
        raise RecordingError(
            f"{recording.path}: the robot description is missing, so the "
            "controller cannot be rebuilt"
        )
    if recording.file_index != 0:
        raise RecordingError(
            f"{recording.path} is file {recording.file_index} of a rotated "
            "run; replay starts from the run's first file"
        )
    description = parse_description(recording.description_toml, f"{recording.path} (stored)")
    locomotion = build_locomotion(description)
    joints = description.joints
    safety = SafetyStage(
        np.array([j.lower for j in joints]),
        np.array([j.upper for j in joints]),
        np.array([j.max_speed for j in joints]),
        initial=np.zeros(len(joints)),
    )
    ticks = recording.ticks
    joint_names = recording.layout.joint_names
    leg_names = recording.layout.leg_names
    replayed = 0
    for k in range(len(ticks.tick)):
        command = _command(ticks.command[k])
        if command is None:
            continue
        attitude = Attitude(*ticks.attitude[k]) if ticks.has_attitude[k] else None
        out = locomotion.step(float(ticks.dt[k]), command, attitude)
        if k == 0:
            raise RecordingError("the controller ran on the first tick: no previous target")
        safety.reset(ticks.target[k - 1])
        safe = safety.apply(out.position[0], out.velocity[0], float(ticks.dt[k])).position
        replayed += 1
        checks = [("joint", joint_names, "target", ticks.target[k], safe)]
        checks += [
            ("leg", leg_names, field, getattr(ticks, field)[k], getattr(locomotion, field)[0])
            for field in ("phase", "amplitude", "offset", "feed")
        ]
        for kind, names, field, recorded, again in checks:
            differ = np.flatnonzero(recorded != again)
            if differ.size:
                i = int(differ[0])
                return VerifyResult(
                    len(ticks.tick),
                    replayed,
                    Mismatch(
                        int(ticks.tick[k]),
                        f"{kind} {names[i]} {field}",
                        float(recorded[i]),
                        float(again[i]),
                    ),
                )
    return VerifyResult(len(ticks.tick), replayed, None)


def _command(recorded: Mapping[str, Any]) -> Command | None:
    if not recorded.get("stepped"):
        return None
    return Command(
        gait=str(recorded["gait"]),
        speed=float(recorded["speed"]),
        amplitude=float(recorded["amplitude"]),
        heading=float(recorded["heading"]),
        walking=bool(recorded["walking"]),
    )


def publish(
    recording: Recording,
    put: Callable[[str, Mapping[str, Any]], None],
    speed: float = 1.0,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Send the recorded telemetry through ``put(stream, payload)`` with the original timing
    (``speed`` × faster); returns the number of ticks sent."""
    if not speed > 0:
        raise ValueError(f"--speed must be positive, got {speed!r}")
    ticks = recording.ticks
    start = time.monotonic()
    for k in range(len(ticks.tick)):
        due = start + float(ticks.t[k] - ticks.t[0]) / speed
        wait = due - time.monotonic()
        if wait > 0:
            sleep(wait)
        tick = int(ticks.tick[k])
        put(
            "joints",
            {
                "tick": tick,
                "name": list(recording.layout.joint_names),
                "target": ticks.target[k].tolist(),
                "measured": [None if np.isnan(v) else float(v) for v in ticks.measured[k]],
            },
        )
        put(
            "cpg",
            {
                "tick": tick,
                "gait": ticks.gait[k],
                "leg": list(recording.layout.leg_names),
                **{
                    f: getattr(ticks, f)[k].tolist()
                    for f in ("phase", "amplitude", "offset", "feed", "support")
                },
            },
        )
        imu: dict[str, Any] = {"tick": tick, "stale": bool(ticks.stale[k])}
        if ticks.has_attitude[k]:
            imu.update(zip(("roll", "pitch", "yaw"), ticks.attitude[k].tolist(), strict=True))
        put("imu", imu)
        put(
            "status",
            {
                "mode": ticks.mode[k],
                **{
                    key: value
                    for key, value in ticks.command[k].items()
                    if key in ("gait", "speed", "amplitude", "heading")
                },
            },
        )
    return len(ticks.tick)
