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
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.locomotion import Attitude, GaitCommand
from firmware_host.app import build_locomotion
from firmware_host.description.load import parse_description
from firmware_host.recording.reader import Recording, RecordingError
from firmware_host.safety import SafetyStage
from firmware_host.telemetry import TICK_STREAMS, Payload, status_payload
from firmware_host.tick_record import LegStates, TickRecord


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
    not_stepped: Mapping[str, int]  # mode -> ticks in it on which the controller did not run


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
    limits = locomotion.layout.limits
    safety = SafetyStage(limits, initial=np.zeros(len(limits.lower)))
    ticks = recording.ticks
    joint_names = recording.layout.joint_names
    leg_names = recording.layout.leg_names
    replayed = 0
    not_stepped: dict[str, int] = {}
    for k, record in enumerate(records(recording)):
        if not record.stepped:
            not_stepped[record.mode] = not_stepped.get(record.mode, 0) + 1
            continue
        out = locomotion.step(record.dt, record.command, record.attitude)
        if k == 0:
            raise RecordingError("the controller ran on the first tick: no previous target")
        safety.reset(ticks.target[k - 1])
        safe = safety.apply(out.position[0], out.velocity[0], record.dt).position
        replayed += 1
        checks = [("joint", joint_names, "target", record.target, safe)]
        checks += [
            ("leg", leg_names, field, getattr(record.legs, field), getattr(locomotion, field)[0])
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
                        record.tick,
                        f"{kind} {names[i]} {field}",
                        float(recorded[i]),
                        float(again[i]),
                    ),
                    not_stepped,
                )
    return VerifyResult(len(ticks.tick), replayed, None, not_stepped)


def records(recording: Recording) -> Iterator[TickRecord]:
    """The :class:`TickRecord` of every recorded tick, as the loop built it: the same
    fields, so the same payloads (:mod:`firmware_host.telemetry`). Two things are not in
    ``/tick`` and come from elsewhere: the active faults from the ``/status`` in force at
    the tick, and the pose not at all (``/tf`` keeps it at 50 Hz): it is None."""
    ticks, statuses = recording.ticks, recording.statuses
    commands: dict[tuple[Any, ...], GaitCommand] = {}
    faults: tuple[Mapping[str, object], ...] = ()
    next_status = 0
    for k in range(len(ticks.tick)):
        t = float(ticks.t[k])
        while next_status < len(statuses) and statuses[next_status].t <= t:
            faults = tuple(statuses[next_status].status.get("faults", ()))
            next_status += 1
        recorded = ticks.command[k]
        key = tuple(recorded.get(f) for f in ("gait", "speed", "amplitude", "heading", "walking"))
        command = commands.get(key)
        if command is None:
            command = commands[key] = GaitCommand(
                gait=str(recorded["gait"]),
                speed=float(recorded["speed"]),
                amplitude=float(recorded["amplitude"]),
                heading=float(recorded["heading"]),
                walking=bool(recorded["walking"]),
            )
        yield TickRecord(
            layout=recording.layout,
            tick=int(ticks.tick[k]),
            t=t,
            dt=float(ticks.dt[k]),
            lateness_us=float(ticks.lateness_us[k]),
            mode=ticks.mode[k],
            command=command,
            stepped=bool(recorded.get("stepped")),
            attitude=Attitude(*ticks.attitude[k].tolist()) if ticks.has_attitude[k] else None,
            target=ticks.target[k],
            measured=ticks.measured[k],
            legs=LegStates(
                ticks.gait[k],
                ticks.phase[k],
                ticks.amplitude[k],
                ticks.offset[k],
                ticks.feed[k],
                ticks.support[k],
                float(ticks.duty[k]),
            ),
            pose=None,
            faults=faults,
        )


def publish(
    recording: Recording,
    put: Callable[[str, Payload], None],
    speed: float = 1.0,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Send the recorded telemetry and status through ``put(stream, payload)`` with the
    original timing (``speed`` × faster); returns the number of ticks sent. The payloads
    are the live ones (:mod:`firmware_host.telemetry`), built from the rebuilt records."""
    if not speed > 0:
        raise ValueError(f"--speed must be positive, got {speed!r}")
    start = time.monotonic()
    sent = 0
    first: float | None = None
    for record in records(recording):
        first = record.t if first is None else first
        wait = start + (record.t - first) / speed - time.monotonic()
        if wait > 0:
            sleep(wait)
        for stream, payload in TICK_STREAMS.items():
            put(stream, payload(record))
        put("status", status_payload(record.mode, record.command, record.faults))
        sent += 1
    return sent
