"""LX-224HV command table, request/reply encoding and units.

Implements §2 of ``docs/ref/lx224hv.md`` (the command table of [P], with
its errata: ANGLE_OFFSET_READ is 19 with Length 3). Both directions are here, host and
servo side, so the simulator in ``sim_stub`` speaks exactly what the driver parses.

- 16-bit fields are little-endian; the offset (int8), POS_READ result and motor speed
  (int16) are two's complement.
- Only ``*_READ`` commands reply, and none replies to broadcast except ID_READ.
- A reply has the Length of its command's reply row; an echoed request (Length 3 for every
  read) therefore never decodes as a reply ("parser trap", §3).
- Units: position 0–1000 = 0–240°, 0.24° per unit, 500 at the centre; the offset uses the
  same unit (±125 ≈ ±30°); voltages are millivolts, temperatures °C, move times ms.

:func:`encode_request` / :func:`encode_reply` build any frame from the command table: the
spec-literal definition, and the encoder of everything but the tick's moves.
The control tick's MOVE_TIME_WRITEs come from :class:`MoveBatch`, which looks the same
bytes up for every servo of a bus at once (a property test in
``tests/lx224/test_lx224_codec_fast.py`` checks them against :func:`encode_request`).
Replies have one decoder, :func:`decode_reply` after ``wire.parse_frames``.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np

from drivers.lx224.wire import BROADCAST_ID, HEADER, MAX_SERVO_ID, Frame

UNIT_DEG = 0.24
UNIT_RAD = math.radians(UNIT_DEG)
CENTER_UNITS = 500
POSITION_MAX = 1000
MOVE_TIME_MAX_MS = 30000
OFFSET_MAX = 125
# 0.18 s per 60° (LX-224HV data, issue 3) = 250 units in 0.18 s.
MAX_SPEED_UNITS_S = (60.0 / UNIT_DEG) / 0.18


class LxCommand(IntEnum):
    """LxCommand numbers of the protocol table (§2)."""

    MOVE_TIME_WRITE = 1
    MOVE_TIME_READ = 2
    MOVE_TIME_WAIT_WRITE = 7
    MOVE_TIME_WAIT_READ = 8
    MOVE_START = 11
    MOVE_STOP = 12
    ID_WRITE = 13
    ID_READ = 14
    ANGLE_OFFSET_ADJUST = 17
    ANGLE_OFFSET_WRITE = 18
    ANGLE_OFFSET_READ = 19
    ANGLE_LIMIT_WRITE = 20
    ANGLE_LIMIT_READ = 21
    VIN_LIMIT_WRITE = 22
    VIN_LIMIT_READ = 23
    TEMP_MAX_LIMIT_WRITE = 24
    TEMP_MAX_LIMIT_READ = 25
    TEMP_READ = 26
    VIN_READ = 27
    POS_READ = 28
    OR_MOTOR_MODE_WRITE = 29
    OR_MOTOR_MODE_READ = 30
    LOAD_OR_UNLOAD_WRITE = 31
    LOAD_OR_UNLOAD_READ = 32
    LED_CTRL_WRITE = 33
    LED_CTRL_READ = 34
    LED_ERROR_WRITE = 35
    LED_ERROR_READ = 36


@dataclass(frozen=True)
class Field:
    """One parameter: ``name``, struct code (B, b, H, h), allowed range ``lo``–``hi``."""

    name: str
    code: str
    lo: int
    hi: int


@dataclass(frozen=True)
class Layout:
    """The parameters of a request or reply; ``ordered`` = first field < second field."""

    fields: tuple[Field, ...] = ()
    ordered: bool = False

    @cached_property
    def _struct(self) -> struct.Struct:
        return struct.Struct("<" + "".join(f.code for f in self.fields))

    @property
    def length(self) -> int:
        """The Length byte of a frame with this layout."""
        return self._struct.size + 3

    def pack(self, values: tuple[int, ...]) -> bytes:
        if len(values) != len(self.fields):
            names = ", ".join(f.name for f in self.fields) or "no values"
            raise ValueError(f"expected {len(self.fields)} values ({names}), got {len(values)}")
        for f, v in zip(self.fields, values, strict=True):
            if not isinstance(v, int) or not f.lo <= v <= f.hi:
                raise ValueError(f"{f.name} = {v!r} outside {f.lo}..{f.hi}")
        if self.ordered and not values[0] < values[1]:
            raise ValueError(f"{self.fields[0].name} must be below {self.fields[1].name}: {values}")
        return self._struct.pack(*values)

    def unpack(self, params: bytes) -> tuple[int, ...]:
        return tuple(self._struct.unpack(params))


_POS = Field("position", "H", 0, POSITION_MAX)
_TIME = Field("time_ms", "H", 0, MOVE_TIME_MAX_MS)
_MOVE = Layout((_POS, _TIME))
_NONE = Layout()
_VIN_FIELDS = (Field("min_mv", "H", 4500, 14000), Field("max_mv", "H", 4500, 14000))
_ANGLE_FIELDS = (Field("min", "H", 0, POSITION_MAX), Field("max", "H", 0, POSITION_MAX))
_MOTOR = Layout(
    (Field("mode", "B", 0, 1), Field("reserved", "B", 0, 0), Field("speed", "h", -1000, 1000))
)


def _u8(name: str, lo: int = 0, hi: int = 255) -> Layout:
    return Layout((Field(name, "B", lo, hi),))


@dataclass(frozen=True)
class Spec:
    """One row of the command table: request layout, reply layout (None = no reply),
    and whether the value survives power-down (an EEPROM write)."""

    request: Layout
    reply: Layout | None = None
    saved: bool = False


SPECS: dict[LxCommand, Spec] = {
    LxCommand.MOVE_TIME_WRITE: Spec(_MOVE),
    LxCommand.MOVE_TIME_READ: Spec(_NONE, _MOVE),
    LxCommand.MOVE_TIME_WAIT_WRITE: Spec(_MOVE),
    LxCommand.MOVE_TIME_WAIT_READ: Spec(_NONE, _MOVE),
    LxCommand.MOVE_START: Spec(_NONE),
    LxCommand.MOVE_STOP: Spec(_NONE),
    LxCommand.ID_WRITE: Spec(_u8("new_id", 0, MAX_SERVO_ID), saved=True),
    LxCommand.ID_READ: Spec(_NONE, _u8("id", 0, MAX_SERVO_ID)),
    LxCommand.ANGLE_OFFSET_ADJUST: Spec(Layout((Field("offset", "b", -OFFSET_MAX, OFFSET_MAX),))),
    LxCommand.ANGLE_OFFSET_WRITE: Spec(_NONE, saved=True),
    LxCommand.ANGLE_OFFSET_READ: Spec(_NONE, Layout((Field("offset", "b", -128, 127),))),
    LxCommand.ANGLE_LIMIT_WRITE: Spec(Layout(_ANGLE_FIELDS, ordered=True), saved=True),
    LxCommand.ANGLE_LIMIT_READ: Spec(_NONE, Layout(_ANGLE_FIELDS)),
    LxCommand.VIN_LIMIT_WRITE: Spec(Layout(_VIN_FIELDS, ordered=True), saved=True),
    LxCommand.VIN_LIMIT_READ: Spec(
        _NONE, Layout((Field("min_mv", "H", 0, 65535), Field("max_mv", "H", 0, 65535)))
    ),
    LxCommand.TEMP_MAX_LIMIT_WRITE: Spec(_u8("max_c", 50, 100), saved=True),
    LxCommand.TEMP_MAX_LIMIT_READ: Spec(_NONE, _u8("max_c")),
    LxCommand.TEMP_READ: Spec(_NONE, _u8("temperature_c")),
    LxCommand.VIN_READ: Spec(_NONE, Layout((Field("vin_mv", "H", 0, 65535),))),
    LxCommand.POS_READ: Spec(_NONE, Layout((Field("position", "h", -32768, 32767),))),
    LxCommand.OR_MOTOR_MODE_WRITE: Spec(_MOTOR),
    LxCommand.OR_MOTOR_MODE_READ: Spec(_NONE, _MOTOR),
    LxCommand.LOAD_OR_UNLOAD_WRITE: Spec(_u8("loaded", 0, 1)),
    LxCommand.LOAD_OR_UNLOAD_READ: Spec(_NONE, _u8("loaded", 0, 1)),
    LxCommand.LED_CTRL_WRITE: Spec(_u8("led_off", 0, 1), saved=True),
    LxCommand.LED_CTRL_READ: Spec(_NONE, _u8("led_off", 0, 1)),
    LxCommand.LED_ERROR_WRITE: Spec(_u8("mask", 0, 7), saved=True),
    LxCommand.LED_ERROR_READ: Spec(_NONE, _u8("mask", 0, 7)),
}

_REPLY_LENGTH: dict[int, int] = {
    int(c): s.reply.length for c, s in SPECS.items() if s.reply is not None
}
_REQUEST_LENGTH: dict[int, int] = {int(c): s.request.length for c, s in SPECS.items()}
UNANSWERED = frozenset(int(c) for c, s in SPECS.items() if s.reply is None)  # the writes


def reply_length(command: LxCommand) -> int:
    """The Length byte of ``command``'s reply; ValueError for a command that never replies."""
    length = _REPLY_LENGTH.get(int(command))
    if length is None:
        raise ValueError(f"{command.name} gets no reply")
    return length


def answers(command: LxCommand, servo_id: int) -> bool:
    """Whether a servo replies to ``command`` sent to ``servo_id`` (broadcast rule, §1)."""
    if int(command) not in _REPLY_LENGTH:
        return False
    return servo_id != BROADCAST_ID or command is LxCommand.ID_READ


@dataclass(frozen=True)
class Message:
    """A decoded request or reply: who, which command, the field values in table order."""

    servo_id: int
    command: LxCommand
    values: tuple[int, ...] = ()


def encode_request(servo_id: int, command: LxCommand, *values: int) -> bytes:
    """Bytes of a host→servo request; ValueError for an out-of-range value or a read sent
    to broadcast that no servo would answer."""
    spec = SPECS[command]
    if servo_id == BROADCAST_ID and spec.reply is not None and command is not LxCommand.ID_READ:
        raise ValueError(f"no servo answers {command.name} sent to broadcast")
    return Frame(servo_id, int(command), spec.request.pack(values)).encode()


def encode_reply(servo_id: int, command: LxCommand, *values: int) -> bytes:
    """Bytes of a servo→host reply to ``command`` (used by the simulated servo)."""
    layout = SPECS[command].reply
    if layout is None:
        raise ValueError(f"{command.name} gets no reply")
    return Frame(servo_id, int(command), layout.pack(values)).encode()


def decode_request(frame: Frame) -> Message | None:
    """The request in ``frame`` as a servo would execute it, or None when the servo would
    ignore it (unknown command, wrong Length, value out of range)."""
    if _REQUEST_LENGTH.get(frame.command) != frame.length:
        return None
    command = LxCommand(frame.command)
    layout = SPECS[command].request
    values = layout.unpack(frame.params)
    try:
        layout.pack(values)
    except ValueError:
        return None
    return Message(frame.servo_id, command, values)


def decode_reply(frame: Frame) -> Message | None:
    """The reply in ``frame``, or None when it is not one (a request, an echo of our own
    request, an unknown command, a Length that does not match the command's reply row)."""
    if _REPLY_LENGTH.get(frame.command) != frame.length or frame.servo_id == BROADCAST_ID:
        return None
    command = LxCommand(frame.command)
    layout = SPECS[command].reply
    assert layout is not None
    return Message(frame.servo_id, command, layout.unpack(frame.params))


class MoveBatch:
    """MOVE_TIME_WRITE to every servo of a bus, one move time: the tick's fast path.

    ``servo_ids`` the servos in order (0–254), ``time_ms`` the move time (0–30000).
    :meth:`encode` returns the bytes of ``encode_request(i, MOVE_TIME_WRITE, position,
    time_ms)`` for every servo, concatenated. All 1001 frames of every servo are built at
    construction (vectorised; some 50 kB per servo), so a tick only looks them up and
    joins them: one allocation, no arithmetic.
    """

    def __init__(self, servo_ids: Sequence[int], time_ms: int) -> None:
        ids = list(servo_ids)
        for servo_id in ids:
            Frame(servo_id, int(LxCommand.MOVE_TIME_WRITE))  # ValueError for an impossible ID
        if not (isinstance(time_ms, int) and 0 <= time_ms <= MOVE_TIME_MAX_MS):
            raise ValueError(f"time_ms = {time_ms!r} outside 0..{MOVE_TIME_MAX_MS}")
        length = SPECS[LxCommand.MOVE_TIME_WRITE].request.length
        size = length + 3
        servo = np.array(ids, dtype=np.int64)[:, None]
        position = np.arange(POSITION_MAX + 1, dtype=np.int64)[None, :]
        fields = [
            *(np.full_like(position, b) for b in HEADER),
            servo,
            np.full_like(position, length),
            np.full_like(position, int(LxCommand.MOVE_TIME_WRITE)),
            position & 0xFF,
            position >> 8,
            np.full_like(position, time_ms & 0xFF),
            np.full_like(position, time_ms >> 8),
        ]
        body = fields[2:]
        fields.append(0xFF - (sum(body[1:], body[0]) & 0xFF))  # the checksum, wire.checksum
        shape = (len(ids), POSITION_MAX + 1)
        frames = np.stack([np.broadcast_to(f, shape) for f in fields], axis=-1)
        blob = frames.astype(np.uint8).tobytes()
        per_servo = size * (POSITION_MAX + 1)
        self.servo_ids = tuple(ids)
        self.time_ms = time_ms
        self._tables = [
            [blob[k : k + size] for k in range(start, start + per_servo, size)]
            for start in range(0, len(blob), per_servo)
        ]

    def encode(self, positions: Sequence[int]) -> bytes:
        """All frames for ``positions`` (0–1000, one per servo, in order); ValueError,
        naming the servo, for a wrong length or a position out of range."""
        if len(positions) != len(self._tables):
            raise ValueError(f"expected {len(self._tables)} positions, got {len(positions)}")
        if min(positions) < 0 or max(positions) > POSITION_MAX:
            bad = next(k for k, p in enumerate(positions) if not 0 <= p <= POSITION_MAX)
            raise ValueError(
                f"servo {self.servo_ids[bad]}: position = {positions[bad]} "
                f"outside 0..{POSITION_MAX}"
            )
        return b"".join([table[p] for table, p in zip(self._tables, positions, strict=True)])


def units_to_deg(units: float) -> float:
    """Servo position units (0–1000) to degrees from the centre (500 = 0°)."""
    return (units - CENTER_UNITS) * UNIT_DEG


def deg_to_units(deg: float) -> float:
    """Degrees from the centre to servo position units (not rounded, not clamped)."""
    return CENTER_UNITS + deg / UNIT_DEG
