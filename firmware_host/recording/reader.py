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
    yaw [rad] (N, 3), NaN where ``has_attitude`` is False; ``stale`` (N,) bool; ``duty``
    (N,) the duty factor β in force (NaN in files older than the field); ``mode``,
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
    duty: FloatArray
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
    """``/tick`` messages gathered into preallocated arrays (doubled when full), so that
    an hour of ticks takes a few hundred MB, not the tens of GB of Python lists."""

    def __init__(self, layout: RecordLayout, capacity: int) -> None:
        self.layout = layout
        self.n = 0
        j, n_legs, size = len(layout.joint_names), len(layout.leg_names), max(capacity, 16)
        shapes: dict[str, tuple[tuple[int, ...], type]] = {
            "tick": ((), np.int64), "t": ((), float), "dt": ((), float),
            "lateness_us": ((), float), "target": ((j,), float), "measured": ((j,), float),
            **dict.fromkeys(_LEG_FIELDS[:-1], ((n_legs,), float)),
            "support": ((n_legs,), bool), "attitude": ((3,), float),
            "has_attitude": ((), bool), "stale": ((), bool), "duty": ((), float),
        }
        self.arrays: dict[str, npt.NDArray[Any]] = {
            k: np.empty((size, *shape), dtype) for k, (shape, dtype) in shapes.items()}
        self.mode: list[str] = []
        self.gait: list[str] = []
        self.command: list[Mapping[str, Any]] = []

    def add(self, msg: dict[str, Any]) -> None:
        joints, legs, att = msg["joints"], msg["legs"], msg["attitude"]
        for group, table, names in (("joints", joints, self.layout.joint_names),
                                    ("legs", legs, self.layout.leg_names)):
            for key in _JOINT_FIELDS if group == "joints" else _LEG_FIELDS:
                if len(table[key]) != len(names):
                    raise RecordingError(f"tick {msg['tick']}: {group}.{key} has "
                                         f"{len(table[key])} values, the layout {len(names)}")
        if self.n == len(self.arrays["tick"]):
            self.arrays = {k: np.concatenate((a, np.empty_like(a))) for k, a in
                           self.arrays.items()}
        i, a = self.n, self.arrays
        measured = joints["measured"]
        missing = set(joints.get("not_measured", ()))
        if missing or None in measured:  # older recordings wrote null for these
            measured = [np.nan if v is None or name in missing else v
                        for name, v in zip(joints["name"], measured, strict=False)]
        present = att.get("roll") is not None
        try:
            for key in ("tick", "t", "dt", "lateness_us"):
                a[key][i] = msg[key]
            a["target"][i] = joints["target"]
            a["measured"][i] = measured
            for name in _LEG_FIELDS:
                a[name][i] = legs[name]
            a["attitude"][i] = [att["roll"], att["pitch"], att["yaw"]] if present else np.nan
            a["duty"][i] = legs.get("duty", np.nan)
        except (TypeError, ValueError) as err:
            raise RecordingError(f"tick {msg['tick']}: a value is not a number ({err})") from err
        a["has_attitude"][i] = present
        a["stale"][i] = att["stale"]
        self.mode.append(msg["mode"])
        self.gait.append(msg["gait"])
        command = msg["command"]
        self.command.append(self.command[-1] if self.command and command == self.command[-1]
                            else command)
        self.n += 1

    def table(self) -> TickTable:
        a = {k: v[: self.n] for k, v in self.arrays.items()}
        return TickTable(
            tick=a["tick"], t=a["t"], dt=a["dt"], lateness_us=a["lateness_us"],
            mode=tuple(self.mode), gait=tuple(self.gait), target=a["target"],
            measured=a["measured"], phase=a["phase"], amplitude=a["amplitude"],
            offset=a["offset"], feed=a["feed"], support=a["support"], attitude=a["attitude"],
            has_attitude=a["has_attitude"], stale=a["stale"], duty=a["duty"],
            command=tuple(self.command),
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
    summary = reader.get_summary()
    if summary is None:
        raise RecordingError(f"{name}: the file has no summary; rebuild it with "
                             f"`gaitd log recover {name}`")
    counts_by_id = summary.statistics.channel_message_counts if summary.statistics else {}
    expected = sum(counts_by_id.get(cid, 0) for cid, channel in summary.channels.items()
                   if channel.topic == "/tick")
    meta = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), None)
    if meta is None:
        raise RecordingError(f"{name}: no '{METADATA_NAME}' metadata: not a gaitd recording")
    description = next((a.data.decode() for a in reader.iter_attachments()
                        if a.name == DESCRIPTION_ATTACHMENT), None)
    layout = RecordLayout(meta["robot_id"], tuple(json.loads(meta["joint_names"])),
                          tuple(json.loads(meta["leg_names"])))
    start_ns = int(meta["start_time_ns"])
    ticks = _TickColumns(layout, expected)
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
