"""What one robot sent on Zenoh, as the live view's messages (issue 14).

:class:`LiveTranslator` reads the :class:`~firmware_host.link.operator.RobotView` a
:class:`~firmware_host.link.operator.RobotFeed` fills (``gaitd watch``'s client) and
returns each new sample once as ``(topic, message)`` pairs, built by the recording's
own message functions (:mod:`firmware_host.recording.messages`):

    telemetry/joints  -> /joint_states, and the /tf of every joint (measured angles)
    telemetry/pose    -> /tf world -> base_link (gaitd sim: where the simulated body is)
    telemetry/imu     -> /tf world -> base_link (a robot: the attitude; level while stale)
    telemetry/cpg     -> /gait
    joints+imu+cpg    -> /tick, once the three of one tick are in (and a status)
    status            -> /status
    log, liveliness   -> /log

Every message is stamped with the wall-clock time it arrived: the robot's ticks are on
its own clock, and Foxglove's live view shows arrival times.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from firmware_host.description.kinematics import Chain
from firmware_host.link.operator import RobotView
from firmware_host.liveview.schemas import SUPPORT_LANE
from firmware_host.recording.messages import (
    DrawnAngles,
    frame_transform,
    joint_transforms,
    log_message,
    split_measured,
    timestamp,
)
from firmware_host.recording.records import LOG_LEVELS

Message = dict[str, Any]
Out = list[tuple[str, Message]]
LOG_NAME = "gaitd.foxglove"


class LiveTranslator:
    """New samples of a :class:`RobotView` → live-view messages (module docstring).

    ``chain`` is the robot's link tree (:func:`~firmware_host.description.kinematics.build_chain`);
    its joints must be the ones ``telemetry/joints`` names, in that order, or the joint
    frames are left out (and said so once on ``/log``).
    """

    def __init__(self, chain: Chain) -> None:
        self.chain = chain
        self._joint_names = chain.joint_names
        self._seen: dict[str, object] = {}  # stream -> the payload last taken (kept: an id
        # could be reused by the next sample once the last one is freed)
        self._events = 0
        self._log: object = None
        self._angles = DrawnAngles(len(self._joint_names))
        self._pending: Mapping[str, Any] | None = None  # joints waiting for imu and cpg
        self._mismatch_told = False
        self._posed = False  # the robot publishes its pose: base_link follows it, not the IMU

    def take(self, view: RobotView, ns: int) -> Out:
        """Messages for everything in ``view`` not taken before; ``ns`` [ns since the
        epoch] stamps them."""
        out: Out = []
        self._liveliness(view, ns, out)
        joints = self._new(view.telemetry.get("joints"), "joints")
        imu = self._new(view.telemetry.get("imu"), "imu")
        cpg = self._new(view.telemetry.get("cpg"), "cpg")
        pose = self._new(view.telemetry.get("pose"), "pose")
        if joints is not None:
            self._joints(joints, ns, out)
            if self._pending is not None:
                self._tick(self._pending, view, ns, out)
            self._pending = joints
        if pose is not None:
            self._posed = True
            out.append(("/tf", frame_transform(ns, (pose["roll"], pose["pitch"], pose["yaw"]),
                                               (pose["x"], pose["y"], pose["z"]))))
        if imu is not None and not self._posed:
            out.append(("/tf", _base_transform(imu, ns)))
        if cpg is not None:
            out.append(("/gait", gait_diagram(cpg, ns)))
        if self._pending is not None and _caught_up(self._pending, view):
            self._tick(self._pending, view, ns, out)
        status = self._new(view.status, "status")
        if status is not None:
            t = view.telemetry.get("joints", {}).get("t", 0.0)
            out.append(("/status", {"t": t, "status": status}))
        self._logs(view, ns, out)
        return out

    def _new(self, payload: Mapping[str, Any] | None, stream: str) -> Mapping[str, Any] | None:
        """``payload`` if it is a sample not taken yet (each sample is a fresh dict)."""
        if payload is None or self._seen.get(stream) is payload:
            return None
        self._seen[stream] = payload
        return payload

    def _joints(self, joints: Mapping[str, Any], ns: int, out: Out) -> None:
        names, target = joints.get("name"), joints.get("target")
        measured = joints.get("measured") or []
        if not isinstance(names, list) or not isinstance(target, list):
            return
        position, not_measured = _measured(measured, names)
        states: dict[str, Any] = {"timestamp": timestamp(ns), "tick": joints["tick"],
                                  "name": names, "position": position, "target": target}
        if not_measured:
            states["not_measured"] = not_measured
        out.append(("/joint_states", states))
        if tuple(names) != self._joint_names or len(measured) != len(names):
            if not self._mismatch_told:
                self._mismatch_told = True
                out.append(("/log", log_message(ns, LOG_LEVELS["warning"], LOG_NAME, (
                    f"the robot's joints {names} are not the description's "
                    f"{list(self._joint_names)}: no joint frames on /tf (pass its --config)"))))
            return
        angles = self._angles.update(measured, [float(t) for t in target])
        out.extend(("/tf", message) for message in joint_transforms(ns, self.chain, angles))

    def _tick(self, joints: Mapping[str, Any], view: RobotView, ns: int, out: Out) -> None:
        """``/tick`` of the pending joints; none before the first status (at most a second
        after connecting): a tick's mode is not known without it."""
        self._pending = None
        status = view.status
        if status is None:
            return
        imu = view.telemetry.get("imu", {})
        cpg = view.telemetry.get("cpg", {})
        stale = bool(imu.get("stale", True))
        measured, not_measured = _measured(joints.get("measured"), joints["name"])
        angles = [imu.get(a) for a in ("roll", "pitch", "yaw")]
        attitude: dict[str, Any] = {"stale": stale}
        if not stale and all(isinstance(a, int | float) for a in angles):
            attitude = dict(zip(("roll", "pitch", "yaw"), angles, strict=True)) | attitude
        out.append(("/tick", {
            "tick": joints["tick"],
            "t": joints.get("t", 0.0),
            "dt": joints.get("dt", 0.0),
            "lateness_us": joints.get("lateness_us", 0.0),
            "mode": status.get("mode", ""),
            "gait": cpg.get("gait", status.get("gait", "")),
            "joints": {"name": joints["name"], "target": joints["target"],
                       "measured": measured}
                      | ({"not_measured": not_measured} if not_measured else {}),
            "legs": {"name": cpg.get("leg", []), "phase": cpg.get("phase", []),
                     "amplitude": cpg.get("amplitude", []), "offset": cpg.get("offset", []),
                     "feed": cpg.get("feed", []), "support": cpg.get("support", []),
                     "duty": cpg.get("duty", 0.0)},
            "attitude": attitude,
            "command": {k: status[k] for k in ("gait", "speed", "amplitude", "heading")
                        if k in status},
        }))

    def _liveliness(self, view: RobotView, ns: int, out: Out) -> None:
        for kind, _ in view.events[self._events:]:
            text = (f"robot {view.robot!r} is alive" if kind == "alive"
                    else f"robot {view.robot!r} went away; waiting for it to come back")
            level = LOG_LEVELS["info" if kind == "alive" else "warning"]
            out.append(("/log", log_message(ns, level, LOG_NAME, text)))
        self._events = len(view.events)

    def _logs(self, view: RobotView, ns: int, out: Out) -> None:
        entries = list(view.log)
        fresh = entries
        for k, entry in enumerate(entries):
            if entry is self._log:
                fresh = entries[k + 1:]
        for entry in fresh:
            level = LOG_LEVELS.get(str(entry.get("level")), LOG_LEVELS["unknown"])
            when = entry.get("time")
            stamp = round(when * 1e9) if isinstance(when, int | float) and when > 0 else ns
            out.append(("/log", log_message(stamp, level, "gaitd", str(entry.get("message", "")))))
        if entries:
            self._log = entries[-1]


def _caught_up(joints: Mapping[str, Any], view: RobotView) -> bool:
    """Whether the imu and cpg samples of the pending joints' tick (or later) are in."""
    tick = joints.get("tick", -1)
    return all(view.telemetry.get(s, {}).get("tick", -1) >= tick for s in ("imu", "cpg"))


def _base_transform(imu: Mapping[str, Any], ns: int) -> Message:
    """``/tf`` world → base_link from ``telemetry/imu``: the attitude, level while stale
    (with no IMU the robot is still drawn); no position (gaitd estimates none)."""
    if imu.get("stale", True):
        return frame_transform(ns, (0.0, 0.0, 0.0))
    return frame_transform(ns, (float(imu["roll"]), float(imu["pitch"]), float(imu["yaw"])))


def gait_diagram(cpg: Mapping[str, Any], ns: int) -> Message:
    """``/gait`` from ``telemetry/cpg``: lane i is i + :data:`SUPPORT_LANE` while leg i is in
    support, i in swing (§3.3: support is the rising half of the thigh signal)."""
    support = [bool(s) for s in cpg.get("support", [])]
    return {
        "timestamp": timestamp(ns),
        "tick": cpg.get("tick", 0),
        "gait": cpg.get("gait", ""),
        "name": list(cpg.get("leg", [])),
        "support": support,
        "phase": list(cpg.get("phase", [])),
        "lane": [i + (SUPPORT_LANE if s else 0.0) for i, s in enumerate(support)],
    }



def _measured(values: Any, names: list[str]) -> tuple[list[float], list[str]]:
    """Telemetry's measured angles (null: not answered yet) as the recording writes them;
    all unknown if they are missing or do not match the names."""
    if not isinstance(values, list) or len(values) != len(names):
        values = [None] * len(names)
    return split_measured([v if isinstance(v, int | float) else None for v in values], names)
