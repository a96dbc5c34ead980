"""Compact records on the pipe from the control loop to the recorder process (issue 7).

Every record is a frame ``<u32 payload length><u8 kind><payload>``. A tick (one per
control tick, docs/design.md §2 step 6) is a fixed-size binary payload, packed without any
per-field Python work: one :class:`struct.Struct` for the scalars, ``ndarray.tobytes()``
for each array. Strings and mappings that change rarely (mode, gait, the command in
force) travel in a JSON ``STATE`` frame only when they change; commands, status and log
messages are JSON frames. The recorder process turns all of it into MCAP JSON messages.

Tick payload, little endian, no padding (J joints, L legs)::

    Q tick   d t [s]   d dt [s]   d lateness [µs]   Q records dropped so far
    d duty factor β in force (Eq. 4)
    B flags (1 = attitude present, 2 = attitude stale, 4 = pose present)
    d roll  d pitch  d yaw [rad]
    d x  d y  d z [m]  d roll  d pitch  d yaw [rad]   the body's pose in the world (NaN: none)
    J·d target [rad]   J·d measured [rad, NaN = not measured]
    L·d phase [rad]    L·d amplitude   L·d offset   L·d feed [rad]   L·? support
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from firmware_host.jsonsafe import dumps

FRAME = struct.Struct("<IB")
"""Frame header: payload length in bytes, :class:`Kind`."""

_F8 = np.dtype("<f8")
_BOOL = np.dtype(np.bool_)
_TICK_SCALARS = "QdddQdBddddddddd"
_ATTITUDE = 1
_STALE = 2
_POSE = 4
_NO_POSE = (math.nan,) * 6

LOG_LEVELS: dict[str, int] = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4,
                              "fatal": 5}
"""``foxglove.Log`` levels by name; the numbers are the schema's ``LogLevel`` values."""


class Kind(enum.IntEnum):
    """What a frame carries."""

    TICK = 1  # binary tick payload
    STATE = 2  # JSON {"mode", "gait", "command"}: in force from the next tick on
    COMMAND = 3  # JSON {"t", "verb", "args", "reply"}
    STATUS = 4  # JSON {"t", "status"}
    LOG = 5  # JSON {"t", "level", "name", "message"}
    END = 6  # JSON {"sent", "dropped"}: the loop closes the recording


@dataclass(frozen=True)
class RecordLayout:
    """What stays fixed for a run: the robot and the order of its joints and legs.

    ``joint_names`` fixes the order of every per-joint array handed to the recorder
    (J entries), ``leg_names`` the order of every per-leg array (L entries).
    """

    robot_id: str
    joint_names: tuple[str, ...]
    leg_names: tuple[str, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.robot_id, str) or not self.robot_id:
            raise ValueError(f"robot_id must be a non-empty string, got {self.robot_id!r}")
        for field in ("joint_names", "leg_names"):
            names = tuple(getattr(self, field))
            if not names or not all(isinstance(n, str) and n for n in names):
                raise ValueError(f"{field} must be non-empty strings, got {names!r}")
            if len(set(names)) != len(names):
                raise ValueError(f"{field} must be unique, got {names!r}")
            object.__setattr__(self, field, names)


@dataclass(frozen=True)
class TickSample:
    """One decoded tick, in the units of :class:`TickCodec` (lists of Python floats)."""

    tick: int
    t: float
    dt: float
    lateness_us: float
    dropped: int
    duty: float
    attitude: tuple[float, float, float] | None
    stale: bool
    pose: tuple[float, float, float, float, float, float] | None  # x, y, z [m], r, p, y [rad]
    target: list[float]
    measured: list[float]
    phase: list[float]
    amplitude: list[float]
    offset: list[float]
    feed: list[float]
    support: list[bool]


class TickCodec:
    """Packs ticks into frames (loop side) and unpacks their payloads (recorder side)."""

    def __init__(self, layout: RecordLayout) -> None:
        j, n_legs = len(layout.joint_names), len(layout.leg_names)
        self.layout = layout
        self._head = struct.Struct("<IB" + _TICK_SCALARS)
        self._body = struct.Struct(
            f"<{_TICK_SCALARS}{j}d{j}d{n_legs}d{n_legs}d{n_legs}d{n_legs}d{n_legs}?"
        )
        self.payload_size = self._body.size
        self.frame_size = FRAME.size + self._body.size
        scalars = len(_TICK_SCALARS)  # value index where each array begins
        self._cuts = [scalars, scalars + j, scalars + 2 * j]
        for _ in range(4):
            self._cuts.append(self._cuts[-1] + n_legs)
        self._fields = (j, j, n_legs, n_legs, n_legs, n_legs)

    def pack(  # noqa: PLR0917 - once per tick, positional is the cheapest call
        self,
        tick: int,
        t: float,
        dt: float,
        lateness_us: float,
        dropped: int,
        attitude: tuple[float, float, float] | None,
        stale: bool,
        target: npt.ArrayLike,
        measured: npt.ArrayLike,
        phase: npt.ArrayLike,
        amplitude: npt.ArrayLike,
        offset: npt.ArrayLike,
        feed: npt.ArrayLike,
        support: npt.ArrayLike,
        duty: float,
        pose: tuple[float, float, float, float, float, float] | None = None,
    ) -> bytes:
        """One tick frame. Arrays may carry a batch axis of 1 (``(1, J)``); any other size
        than J (joints) or L (legs) values raises :class:`ValueError`. ``pose`` is the
        body in the world (x, y, z [m], roll, pitch, yaw [rad]) when something knows it;
        ``duty`` the duty factor β in force (Eq. 4)."""
        if attitude is None:
            flags, roll, pitch, yaw = (_STALE if stale else 0), math.nan, math.nan, math.nan
        elif len(attitude) == 3:
            flags = _ATTITUDE | (_STALE if stale else 0)
            roll, pitch, yaw = attitude
        else:
            raise ValueError(f"attitude must be (roll, pitch, yaw) or None, got {attitude!r}")
        if pose is None:
            pose = _NO_POSE
        elif len(pose) == 6:
            flags |= _POSE
        else:
            raise ValueError(f"pose must be (x, y, z, roll, pitch, yaw) or None, got {pose!r}")
        try:
            head = self._head.pack(self.payload_size, Kind.TICK, tick, t, dt, lateness_us,
                                   dropped, duty, flags, roll, pitch, yaw, *pose)
        except struct.error as err:
            raise ValueError(f"tick record: tick must be an int >= 0, and t, dt, lateness_us, "
                             f"duty, the attitude and the pose must be numbers ({err})") from err
        asarray = np.asarray
        frame = b"".join((
            head,
            asarray(target, _F8).tobytes(), asarray(measured, _F8).tobytes(),
            asarray(phase, _F8).tobytes(), asarray(amplitude, _F8).tobytes(),
            asarray(offset, _F8).tobytes(), asarray(feed, _F8).tobytes(),
            asarray(support, _BOOL).tobytes(),
        ))
        if len(frame) != self.frame_size:
            raise ValueError(self._size_error(target, measured, phase, amplitude, offset, feed,
                                              support))
        return frame

    def _size_error(self, *arrays: npt.ArrayLike) -> str:
        names = ("target", "measured", "phase", "amplitude", "offset", "feed", "support")
        wanted = (*self._fields, self._fields[-1])
        wrong = [f"{name} has {np.size(a)} values, expected {n}"
                 for name, a, n in zip(names, arrays, wanted, strict=True) if np.size(a) != n]
        return "tick record does not match the layout: " + ("; ".join(wrong) or "bad dtype")

    def unpack(self, payload: bytes) -> TickSample:
        """Decode a tick payload (the frame without its 5-byte header)."""
        values = self._body.unpack(payload)
        c = self._cuts
        tick, t, dt, lateness, dropped, duty, flags, roll, pitch, yaw = values[:10]
        return TickSample(
            tick=tick, t=t, dt=dt, lateness_us=lateness, dropped=dropped, duty=duty,
            attitude=(roll, pitch, yaw) if flags & _ATTITUDE else None,
            stale=bool(flags & _STALE), pose=values[10:16] if flags & _POSE else None,
            target=list(values[c[0]:c[1]]), measured=list(values[c[1]:c[2]]),
            phase=list(values[c[2]:c[3]]), amplitude=list(values[c[3]:c[4]]),
            offset=list(values[c[4]:c[5]]), feed=list(values[c[5]:c[6]]),
            support=list(values[c[6]:]),
        )


def _jsonable(value: object) -> Any:
    """``json.dumps`` fallback: numpy scalars and arrays, enums; anything else as text."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, Sequence | set | frozenset):
        return list(value)
    return str(value)


def json_frame(kind: Kind, obj: object) -> bytes:
    """A JSON frame of ``obj``; non-finite floats are written as ``null``."""
    payload = dumps(obj, default=_jsonable).encode()
    return FRAME.pack(len(payload), kind) + payload


def log_level(level: int | str) -> int:
    """A ``foxglove.Log`` level (0–5) from its number or its name (``"warning"``)."""
    if isinstance(level, str) and level.lower() in LOG_LEVELS:
        return LOG_LEVELS[level.lower()]
    if isinstance(level, int) and not isinstance(level, bool) and 0 <= level <= 5:
        return level
    raise ValueError(f"log level must be 0..5 or one of {', '.join(LOG_LEVELS)}; "
                     f"got {level!r}")
