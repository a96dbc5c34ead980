"""MIT Mini Cheetah CAN wire format: pure bit packing, no I/O (docs/ref/mit-can.md §1).

After Ben Katz's firmware (``bgkatz/motorcontrol``: ``can.c`` ``pack_reply`` /
``unpack_cmd``, ``math_ops.c``). All quantities here are in *motor* units: position [rad],
velocity [rad/s], torque [N·m], kp [N·m/rad], kd [N·m·s/rad]; the joint mapping (sign,
zero offset) lives in :mod:`drivers.mit_can.models`.

Command, host → motor (ID = motor CAN_ID, 8 bytes, big-endian bit fields)::

    p[15:8] | p[7:0] | v[11:4] | v[3:0] kp[11:8] | kp[7:0] | kd[11:4] | kd[3:0] t[11:8] | t[7:0]

Reply, motor → host (ID = CAN_MASTER, 6 bytes; CubeMars AK firmware adds 2)::

    id | p[15:8] | p[7:0] | v[11:4] | v[3:0] t[11:8] | t[7:0] [| temperature | error code]

Special frames are ``FF FF FF FF FF FF FF`` followed by ``FC`` (enter motor mode), ``FD``
(exit motor mode) or ``FE`` (set the current position as zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from drivers.mit_can.models import MotorLimits

P_BITS = 16
V_BITS = 12
KP_BITS = 12
KD_BITS = 12
T_BITS = 12
COMMAND_LENGTH = 8
REPLY_LENGTHS = (6, 8)

_SPECIAL_PREFIX = b"\xff" * 7
# A command with every other field at its maximum and torque code 0xFFC–0xFFE would read
# as a special frame; its torque code is lowered to this (1–3 LSB, < 0.03 N·m at T_MAX 18).
_T_CODE_BELOW_SPECIAL = 0xFFB
_ALL_MAX_BUT_TORQUE = 0xFFFF_FFFF_FFFF_F000

ERROR_NAMES: dict[int, str] = {
    0: "ok",
    1: "over-temperature",
    2: "over-current",
    3: "over-voltage",
    4: "under-voltage",
    5: "encoder",
    6: "phase-current unbalance",
}


class Special(IntEnum):
    """Byte 7 of the special frames (firmware ``stm32f4xx_it.c``)."""

    ENTER_MOTOR_MODE = 0xFC
    EXIT_MOTOR_MODE = 0xFD
    SET_ZERO = 0xFE


@dataclass(frozen=True)
class Command:
    """A decoded command frame, motor units."""

    position: float
    velocity: float
    kp: float
    kd: float
    torque: float


@dataclass(frozen=True)
class Reply:
    """A decoded reply frame, motor units.

    ``position_code`` is the raw 16-bit position field, kept so the driver can unwrap
    exactly. ``temperature`` [°C] and ``error_code`` exist only in 8-byte replies.
    """

    can_id: int
    position_code: int
    position: float
    velocity: float
    torque: float
    temperature: int | None
    error_code: int | None


def error_name(code: int) -> str:
    """Human-readable name of a CubeMars error code (docs/ref/mit-can.md §1 table)."""
    return ERROR_NAMES.get(code, f"unknown error {code}")


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """The firmware's mapping (``math_ops.c``): scale and truncate toward zero.

    No clamping, exactly as on the motor: a value outside ``[lo, hi]`` yields a code outside
    ``[0, 2**bits − 1]``, and the packers keep only the low ``bits`` bits (it wraps).
    """
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(code: int, lo: float, hi: float, bits: int) -> float:
    """Inverse of :func:`float_to_uint`; linear, so it also maps unwrapped codes."""
    return code * (hi - lo) / ((1 << bits) - 1) + lo


def encode(x: float, lo: float, hi: float, bits: int) -> int:
    """Host-side encoding: clamp ``x`` to ``[lo, hi]`` first, then :func:`float_to_uint`.

    The firmware does not clamp, so an unclamped out-of-range value would wrap around to
    the opposite end of the range. NaN has no code and raises ``ValueError``.
    """
    if math.isnan(x):
        raise ValueError("NaN cannot be encoded in an MIT command")
    return float_to_uint(min(max(x, lo), hi), lo, hi, bits)


def pack_command_codes(p: int, v: int, kp: int, kd: int, t: int) -> bytes:
    """Pack already-encoded fields (p 16 bit, the others 12 bit) into a command frame.

    If the result would be a special frame (every field at its maximum), the torque code
    is lowered so that the motor still reads it as a command.
    """
    word = (p << 48) | (v << 36) | (kp << 24) | (kd << 12)
    if word == _ALL_MAX_BUT_TORQUE and 0xFFC <= t <= 0xFFE:
        t = _T_CODE_BELOW_SPECIAL
    return (word | t).to_bytes(8, "big")


def pack_command(
    limits: MotorLimits, *, position: float, velocity: float, kp: float, kd: float, torque: float
) -> bytes:
    """Build a command frame; every field is clamped to its range of ``limits`` first."""
    return pack_command_codes(
        encode(position, -limits.p_max, limits.p_max, P_BITS),
        encode(velocity, -limits.v_max, limits.v_max, V_BITS),
        encode(kp, 0.0, limits.kp_max, KP_BITS),
        encode(kd, 0.0, limits.kd_max, KD_BITS),
        encode(torque, -limits.t_max, limits.t_max, T_BITS),
    )


def unpack_command(limits: MotorLimits, data: bytes) -> Command:
    """Decode a command frame as the firmware's ``unpack_cmd`` does (the motor side)."""
    if len(data) != COMMAND_LENGTH:
        raise ValueError(f"an MIT command has {COMMAND_LENGTH} bytes, got {len(data)}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return Command(
        position=uint_to_float(p, -limits.p_max, limits.p_max, P_BITS),
        velocity=uint_to_float(v, -limits.v_max, limits.v_max, V_BITS),
        kp=uint_to_float(kp, 0.0, limits.kp_max, KP_BITS),
        kd=uint_to_float(kd, 0.0, limits.kd_max, KD_BITS),
        torque=uint_to_float(t, -limits.t_max, limits.t_max, T_BITS),
    )


def pack_reply(
    limits: MotorLimits,
    can_id: int,
    position: float,
    velocity: float,
    torque: float,
    *,
    temperature: int | None = None,
    error_code: int | None = None,
) -> bytes:
    """Build a reply frame as the firmware's ``pack_reply`` does (the motor side).

    Unclamped, like the firmware: a position beyond ±P_MAX wraps to the other end. With
    ``temperature`` [°C, 0–255] and ``error_code`` given, the frame is the 8-byte form.
    """
    p = float_to_uint(position, -limits.p_max, limits.p_max, P_BITS) & 0xFFFF
    v = float_to_uint(velocity, -limits.v_max, limits.v_max, V_BITS) & 0xFFF
    t = float_to_uint(torque, -limits.t_max, limits.t_max, T_BITS) & 0xFFF
    frame = bytes((can_id, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF))
    if temperature is None and error_code is None:
        return frame
    if temperature is None or error_code is None:
        raise ValueError("an 8-byte reply needs both temperature and error_code")
    return frame + bytes((temperature, error_code))


def unpack_reply(limits: MotorLimits, data: bytes) -> Reply:
    """Decode a 6- or 8-byte reply frame; other lengths raise ``ValueError``."""
    if len(data) not in REPLY_LENGTHS:
        raise ValueError(f"an MIT reply has 6 or 8 bytes, got {len(data)}")
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    long_form = len(data) == 8
    return Reply(
        can_id=data[0],
        position_code=p,
        position=uint_to_float(p, -limits.p_max, limits.p_max, P_BITS),
        velocity=uint_to_float(v, -limits.v_max, limits.v_max, V_BITS),
        torque=uint_to_float(t, -limits.t_max, limits.t_max, T_BITS),
        temperature=data[6] if long_form else None,
        error_code=data[7] if long_form else None,
    )


def special_frame(kind: Special) -> bytes:
    """The 8 data bytes of a special frame."""
    return _SPECIAL_PREFIX + bytes((kind,))


def parse_special(data: bytes) -> Special | None:
    """The special frame ``data`` is, or ``None`` for an ordinary command."""
    if len(data) != COMMAND_LENGTH or data[:7] != _SPECIAL_PREFIX:
        return None
    try:
        return Special(data[7])
    except ValueError:
        return None
