"""Read a gaitd recording back into typed records (issue 7: replay, log info, plot).

:func:`read_recording` returns everything replay needs from one file: the metadata
(robot id, software version, start time, joint and leg order), the robot description
TOML from the ``robot.toml`` attachment, every tick as columns (arrays with the tick
axis first), and the commands, status and log messages. A file torn by a crash has no
summary and is refused with a pointer to ``gaitd log recover``.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from mcap.exceptions import McapError
from mcap.reader import make_reader

from firmware_host.recording.records import RecordLayout
from firmware_host.recording.sink import DESCRIPTION_ATTACHMENT, METADATA_NAME

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class RecordingError(ValueError):
    """A file cannot be read as a gaitd recording; ``str()`` says why and what to do."""


@dataclass(frozen=True)
class TickTable:
    """Every ``/tick`` of a file, N ticks, J joints, L legs (layout order).

    ``tick`` (N,) int; ``t``, ``dt`` [s], ``lateness_us`` [µs] (N,); ``target``,
    ``measured`` [rad] (N, J), NaN where not measured; ``phase`` [rad], ``amplitude``,
    ``offset``, ``feed`` [rad] (N, L); ``support`` (N, L) bool; ``attitude`` roll, pitch,
    yaw [rad] (N, 3), NaN where ``has_attitude`` is False; ``stale`` (N,) bool; ``mode``,
    ``gait`` and ``command`` (the command state in force) per tick.
    """

    tick: npt.NDArray[np.int64]
    t: FloatArray
    dt: FloatArray
    lateness_us: FloatArray
    mode: tuple[str, ...]
    gait: tuple[str, ...]
    target: FloatArray
    measured: FloatArray
    phase: FloatArray
    amplitude: FloatArray
    offset: FloatArray
    feed: FloatArray
    support: BoolArray
    attitude: FloatArray
    has_attitude: BoolArray
    stale: BoolArray
    command: tuple[Mapping[str, Any], ...]

    def __len__(self) -> int:
        return len(self.tick)


@dataclass(frozen=True)
class CommandRecord:
    """An operator command (``/command``): loop time ``t`` [s], verb, args, reply."""

    t: float
    verb: str
    args: Mapping[str, Any]
    reply: Mapping[str, Any]


@dataclass(frozen=True)
class StatusRecord:
    """A ``/status`` message: loop time ``t`` [s] and the status mapping."""

    t: float
    status: Mapping[str, Any]


@dataclass(frozen=True)
class LogRecord:
    """A ``/log`` message; ``t`` [s] since the recording started, ``level`` 0–5."""

    t: float
    level: int
    name: str
    message: str


@dataclass(frozen=True)
class Recording:
    """One recorded file, read back."""

    path: str
    robot_id: str
    software_version: str
    start_time: str
    start_time_ns: int
    file_index: int
    layout: RecordLayout
    description_toml: str | None  # None: the attachment is missing (a file torn early)
    ticks: TickTable
    commands: tuple[CommandRecord, ...]
    statuses: tuple[StatusRecord, ...]
    logs: tuple[LogRecord, ...]
    channel_counts: Mapping[str, int]


_JOINT_FIELDS = ("target", "measured")
_LEG_FIELDS = ("phase", "amplitude", "offset", "feed", "support")


class _TickColumns:
    def __init__(self, layout: RecordLayout) -> None:
        self.layout = layout
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "tick", "t", "dt", "lateness_us", "mode", "gait", *_JOINT_FIELDS, *_LEG_FIELDS,
            "attitude", "has_attitude", "stale", "command")}
        self._command: Mapping[str, Any] | None = None

    def add(self, msg: dict[str, Any]) -> None:
        rows, joints, legs, att = self.rows, msg["joints"], msg["legs"], msg["attitude"]
        for group, table, names in (("joints", joints, self.layout.joint_names),
                                    ("legs", legs, self.layout.leg_names)):
            for key in _JOINT_FIELDS if group == "joints" else _LEG_FIELDS:
                if len(table[key]) != len(names):
                    raise RecordingError(f"tick {msg['tick']}: {group}.{key} has "
                                         f"{len(table[key])} values, the layout {len(names)}")
        for key in ("tick", "t", "dt", "lateness_us", "mode", "gait"):
            rows[key].append(msg[key])
        rows["target"].append(joints["target"])
        rows["measured"].append([np.nan if v is None else v for v in joints["measured"]])
        for name in _LEG_FIELDS:
            rows[name].append(legs[name])
        present = att["roll"] is not None
        rows["attitude"].append([att[k] for k in ("roll", "pitch", "yaw")] if present
                                else [np.nan] * 3)
        rows["has_attitude"].append(present)
        rows["stale"].append(att["stale"])
        command = msg["command"]
        if command != self._command:
            self._command = command
        rows["command"].append(self._command)

    def table(self) -> TickTable:
        r = self.rows
        j, n_legs = len(self.layout.joint_names), len(self.layout.leg_names)

        def grid(key: str, width: int, dtype: type) -> Any:
            return np.array(r[key], dtype=dtype).reshape(len(r["tick"]), width)

        return TickTable(
            tick=np.array(r["tick"], dtype=np.int64), t=np.array(r["t"], dtype=float),
            dt=np.array(r["dt"], dtype=float),
            lateness_us=np.array(r["lateness_us"], dtype=float),
            mode=tuple(r["mode"]), gait=tuple(r["gait"]),
            target=grid("target", j, float), measured=grid("measured", j, float),
            phase=grid("phase", n_legs, float), amplitude=grid("amplitude", n_legs, float),
            offset=grid("offset", n_legs, float), feed=grid("feed", n_legs, float),
            support=grid("support", n_legs, bool), attitude=grid("attitude", 3, float),
            has_attitude=np.array(r["has_attitude"], dtype=bool),
            stale=np.array(r["stale"], dtype=bool), command=tuple(r["command"]),
        )


def read_recording(path: str | Path) -> Recording:
    """Read one recorded MCAP file completely (ticks in log-time order)."""
    name = str(path)
    try:
        with Path(path).open("rb") as stream:
            return _read(name, stream)
    except RecordingError:
        raise
    except OSError as err:
        raise RecordingError(f"{name}: cannot read: {err.strerror or err}") from err
    except (KeyError, TypeError, json.JSONDecodeError) as err:
        raise RecordingError(f"{name}: a message does not have the gaitd layout "
                             f"({type(err).__name__}: {err})") from err
    except (McapError, EOFError, struct.error, ValueError) as err:
        raise RecordingError(f"{name}: not a complete MCAP file ({type(err).__name__}: "
                             f"{err}); a file torn by a crash can be rebuilt with "
                             f"`gaitd log recover {name}`") from err


def _read(name: str, stream: Any) -> Recording:
    reader = make_reader(stream)
    if reader.get_summary() is None:
        raise RecordingError(f"{name}: the file has no summary; rebuild it with "
                             f"`gaitd log recover {name}`")
    meta = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), None)
    if meta is None:
        raise RecordingError(f"{name}: no '{METADATA_NAME}' metadata: not a gaitd recording")
    description = next((a.data.decode() for a in reader.iter_attachments()
                        if a.name == DESCRIPTION_ATTACHMENT), None)
    layout = RecordLayout(meta["robot_id"], tuple(json.loads(meta["joint_names"])),
                          tuple(json.loads(meta["leg_names"])))
    start_ns = int(meta["start_time_ns"])
    ticks = _TickColumns(layout)
    commands: list[CommandRecord] = []
    statuses: list[StatusRecord] = []
    logs: list[LogRecord] = []
    counts: dict[str, int] = {}
    for _schema, channel, message in reader.iter_messages():
        topic = channel.topic
        counts[topic] = counts.get(topic, 0) + 1
        if topic == "/tf":
            continue
        body = json.loads(message.data)
        if topic == "/tick":
            ticks.add(body)
        elif topic == "/command":
            commands.append(CommandRecord(body["t"], body["verb"], body["args"], body["reply"]))
        elif topic == "/status":
            statuses.append(StatusRecord(body["t"], body["status"]))
        elif topic == "/log":
            logs.append(LogRecord((message.log_time - start_ns) / 1e9, body["level"],
                                  body["name"], body["message"]))
    return Recording(
        path=name, robot_id=meta["robot_id"], software_version=meta["software_version"],
        start_time=meta["start_time"], start_time_ns=start_ns,
        file_index=int(meta.get("file_index", "0")), layout=layout,
        description_toml=description, ticks=ticks.table(), commands=tuple(commands),
        statuses=tuple(statuses), logs=tuple(logs), channel_counts=counts,
    )
