"""The JSON payloads of docs/design.md §6, built from a :class:`TickRecord` and nothing else.

Live telemetry (:mod:`firmware_host.service_io`) and ``gaitd replay --publish``
(:mod:`firmware_host.replay`) both call these functions on a record, the first on the
tick's own, the second on one rebuilt from the recording; so a field added here appears
in both, and a field the recording cannot rebuild cannot be added without a failing test
(``tests/service/test_telemetry_replay.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from typing import Any

from controllers.locomotion import GaitCommand
from firmware_host.clock import LoopSnapshot
from firmware_host.jsonsafe import nullable
from firmware_host.tick_record import TickRecord

Payload = dict[str, Any]


def command_fields(command: GaitCommand) -> Payload:
    """The operator's settings in a command: gait, speed, amplitude, heading."""
    return {
        "gait": command.gait,
        "speed": command.speed,
        "amplitude": command.amplitude,
        "heading": command.heading,
    }


def status_payload(
    mode: str, command: GaitCommand, faults: Sequence[Mapping[str, object]]
) -> Payload:
    """``status``: mode, the command in force and the active faults."""
    return {"mode": mode, **command_fields(command), "faults": list(faults)}


def recorded_command(record: TickRecord) -> Payload:
    """The ``command`` of a ``/tick``: the settings in force, whether the controller ran
    (``stepped``) and whether it walked."""
    return {
        **command_fields(record.command),
        "stepped": record.stepped,
        "walking": record.stepped and record.command.walking,
    }


def joints_payload(record: TickRecord) -> Payload:
    """``telemetry/joints``: the tick's timing (``t``, ``dt`` [s], ``lateness_us``), targets
    after the safety stage and measured positions [rad]."""
    return {
        "tick": record.tick,
        "t": record.t,
        "dt": record.dt,
        "lateness_us": record.lateness_us,
        "name": list(record.layout.joint_names),
        "target": record.target.tolist(),
        "measured": nullable(record.measured.tolist()),
    }


def imu_payload(record: TickRecord) -> Payload:
    """``telemetry/imu``: the attitude [rad], or only ``stale`` while there is none."""
    attitude = record.attitude
    if attitude is None:
        return {"tick": record.tick, "stale": True}
    return {
        "tick": record.tick,
        "stale": False,
        "roll": attitude.roll,
        "pitch": attitude.pitch,
        "yaw": attitude.yaw,
    }


def cpg_payload(record: TickRecord) -> Payload:
    """``telemetry/cpg``: the leg states of the GD-CPG network and the duty factor."""
    legs = record.legs
    if legs is None:
        raise ValueError(f"tick {record.tick}: the record was built without its leg states")
    return {
        "tick": record.tick,
        "gait": legs.gait,
        "leg": list(record.layout.leg_names),
        "phase": legs.phase.tolist(),
        "amplitude": legs.amplitude.tolist(),
        "offset": legs.offset.tolist(),
        "feed": legs.feed.tolist(),
        "support": legs.support.tolist(),
        "duty": legs.duty,
    }


TICK_STREAMS: dict[str, Callable[[TickRecord], Payload]] = {
    "joints": joints_payload,
    "imu": imu_payload,
    "cpg": cpg_payload,
}
"""The telemetry streams built from a tick record alone, live and replayed alike."""
LEG_STREAM = "cpg"
"""The one stream that needs the record's leg states."""


def health_payload(tick: int, health: Payload) -> Payload:
    """``telemetry/health``: per joint, as its driver last saw it (``gaitd watch``):
    ``temperature_c`` [°C], ``voltage_v`` [V] (null where the device does not say),
    ``missed`` replies since start, ``responding`` now
    (:meth:`firmware_host.hardware.Hardware.joint_health`)."""
    return {"tick": tick, **health}


def pose_payload(record: TickRecord) -> Payload:
    """``telemetry/pose``: the body in the world, x, y, z [m], roll, pitch, yaw [rad] (live
    only, and only where something knows it: the simulated world's ground truth in ``gaitd
    sim``; a recording keeps it in ``/tf``)."""
    assert record.pose is not None, "published only for a record with a pose"
    x, y, z, roll, pitch, yaw = record.pose
    return {"tick": record.tick, "x": x, "y": y, "z": z, "roll": roll, "pitch": pitch,
            "yaw": yaw}


def loop_payload(tick: int, snapshot: LoopSnapshot, overruns_total: int) -> Payload:
    """``telemetry/loop``: loop statistics of the last second (live only: a recording
    keeps each tick's lateness, not the loop's work time)."""
    return {"tick": tick, **asdict(snapshot), "overruns_total": overruns_total}
