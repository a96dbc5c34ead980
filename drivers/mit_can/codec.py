"""MIT Mini Cheetah CAN wire format: pure bit packing, no I/O (docs/ref/mit-can.md §1).

After Ben Katz's firmware (``bgkatz/motorcontrol``: ``can.c`` ``pack_reply`` /
``unpack_cmd``, ``math_ops.c``). Units: position [rad], velocity [rad/s], torque [N·m],
kp [N·m/rad], kd [N·m·s/rad]; the module-level functions work in *motor* units, while
:func:`pack_joint_command`, :class:`CommandEncoder` and :class:`ReplyDecoder` take a
:class:`~drivers.mit_can.models.MotorJoint` and work in *joint* units (its sign, zero
offset and limits).

Command, host → motor (ID = motor CAN_ID, 8 bytes, big-endian bit fields)::

    p[15:8] | p[7:0] | v[11:4] | v[3:0] kp[11:8] | kp[7:0] | kd[11:4] | kd[3:0] t[11:8] | t[7:0]

Reply, motor → host (ID = CAN_MASTER, 6 bytes; CubeMars AK firmware adds 2)::

    id | p[15:8] | p[7:0] | v[11:4] | v[3:0] t[11:8] | t[7:0] [| temperature | error code]

Special frames are ``FF FF FF FF FF FF FF`` followed by ``FC`` (enter motor mode), ``FD``
(exit motor mode) or ``FE`` (set the current position as zero).

One encoder and one decoder per frame type:

============  =========================================  ==========================
frame         host side (the driver's fast path)         motor side (``sim_stub``)
============  =========================================  ==========================
command       :class:`CommandEncoder` (joint units)       :func:`unpack_command`
reply         :class:`ReplyDecoder` (joint units)         :func:`pack_reply`
============  =========================================  ==========================

:func:`pack_command` / :func:`pack_joint_command` and :func:`unpack_reply` are the
spec-literal definitions of the host side, written as the firmware's ``math_ops.c`` and the
byte table read; the fast classes, which the driver uses, precompute their constants. The
encoder evaluates the very same floating-point expressions as the reference, so its bytes
are identical; the decoder folds them into one multiply-add per field, equal to the last
ulp or two (property tests in ``tests/mit_can/test_mitcan_codec_fast.py``). Both stay
scalar: a bus carries three motors, too few for numpy's per-call overhead to pay.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from drivers.mit_can.models import MotorJoint, MotorLimits

P_BITS = 16
V_BITS = 12
KP_BITS = 12
KD_BITS = 12
T_BITS = 12
COMMAND_LENGTH = 8
REPLY_LENGTHS = (6, 8)

_SPECIAL_PREFIX = b"\xff" * 7
_P_CODES = float((1 << P_BITS) - 1)  # the (1 << bits) − 1 of math_ops.c, as the float it becomes
_V_CODES = float((1 << V_BITS) - 1)
_KP_CODES = float((1 << KP_BITS) - 1)
_KD_CODES = float((1 << KD_BITS) - 1)
_T_CODES = float((1 << T_BITS) - 1)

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
class MitCommand:
    """The content of one command frame (the data of a ``can.Message``), motor units."""

    position: float
    velocity: float
    kp: float
    kd: float
    torque: float


@dataclass(frozen=True)
class MitReply:
    """The content of one reply frame (the data of a ``can.Message``), motor units.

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
    """Pack already-encoded fields (p 16 bit, the others 12 bit) into a command frame, byte
    by byte as the table of docs/ref/mit-can.md §1 lays them out.

    If the result would be a special frame (every field at its maximum), the torque code
    is lowered so that the motor still reads it as a command.
    """
    if p == 0xFFFF and v == kp == kd == 0xFFF and 0xFFC <= t <= 0xFFE:
        t = _T_CODE_BELOW_SPECIAL
    return bytes(
        (
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        )
    )


def pack_command(
    limits: MotorLimits, *, position: float, velocity: float, kp: float, kd: float, torque: float
) -> bytes:
    """Build a command frame in motor units; every field is clamped to its range of
    ``limits`` first. The spec-literal reference (tests build motor-unit frames with it)."""
    return pack_command_codes(
        encode(position, -limits.p_max, limits.p_max, P_BITS),
        encode(velocity, -limits.v_max, limits.v_max, V_BITS),
        encode(kp, 0.0, limits.kp_max, KP_BITS),
        encode(kd, 0.0, limits.kd_max, KD_BITS),
        encode(torque, -limits.t_max, limits.t_max, T_BITS),
    )


@functools.cache
def position_code_band(joint: MotorJoint) -> tuple[int, int]:
    """The lowest and highest position code whose decoded joint angle lies inside the
    joint's limits (the firmware's decoding, :func:`uint_to_float`, then
    :meth:`MotorJoint.to_joint`), found by decoding all 65 536. Reference for
    :class:`CommandEncoder`, which finds the same band by a local search; ValueError if no
    code is inside."""
    p_max = joint.motor_limits.p_max
    codes = np.arange(1 << P_BITS)
    # uint_to_float over every code; numpy rounds each operation as Python floats do.
    angles = joint.zero_offset + joint.sign * (codes * (p_max - -p_max) / _P_CODES + -p_max)
    inside = np.flatnonzero((joint.lower <= angles) & (angles <= joint.upper))
    if inside.size == 0:
        raise ValueError(f"joint {joint.name!r}: limits narrower than one position code")
    return int(inside[0]), int(inside[-1])


def pack_joint_command(
    joint: MotorJoint, *, position: float, velocity: float, kp: float, kd: float, torque: float
) -> bytes:
    """The command frame for joint-unit targets, spec-literal: what :class:`CommandEncoder`
    must send, byte for byte.

    ``position`` [rad] is clamped to the joint's limits and its code to
    :func:`position_code_band`, so not even the firmware's truncation puts the target
    outside the limits; velocity [rad/s] and torque [N·m] turn with ``joint.sign``; every
    field is then clamped to the motor's range as in :func:`pack_command`. ±inf clamps
    like any other out-of-range value; NaN raises ValueError.
    """
    lim = joint.motor_limits
    lo, hi = position_code_band(joint)
    q = min(max(position, joint.lower), joint.upper)
    p = min(max(encode(joint.to_motor(q), -lim.p_max, lim.p_max, P_BITS), lo), hi)
    return pack_command_codes(
        p,
        encode(joint.sign * velocity, -lim.v_max, lim.v_max, V_BITS),
        encode(kp, 0.0, lim.kp_max, KP_BITS),
        encode(kd, 0.0, lim.kd_max, KD_BITS),
        encode(joint.sign * torque, -lim.t_max, lim.t_max, T_BITS),
    )


class CommandEncoder:
    """Joint-unit targets → command frame for one motor: the driver's fast path.

    Byte-identical to :func:`pack_joint_command` for every input, NaN included (it raises
    ValueError, from ``int()``): the same expressions, with the ranges and the position
    code band worked out once. If-chains rather than min/max (half the time in CPython),
    and one integer word instead of eight bytes.
    """

    __slots__ = (
        "kd_max",
        "kp_max",
        "lower",
        "p_hi",
        "p_lo",
        "p_max",
        "p_span",
        "sign",
        "t_max",
        "t_span",
        "upper",
        "v_max",
        "v_span",
        "zero",
    )

    def __init__(self, joint: MotorJoint) -> None:
        lim = joint.motor_limits
        self.sign = joint.sign
        self.zero = joint.zero_offset
        self.lower, self.upper = joint.lower, joint.upper
        # (hi − lo) of math_ops.c for the symmetric ranges: p_max − (−p_max), exactly.
        self.p_max, self.p_span = lim.p_max, lim.p_max - -lim.p_max
        self.v_max, self.v_span = lim.v_max, lim.v_max - -lim.v_max
        self.t_max, self.t_span = lim.t_max, lim.t_max - -lim.t_max
        self.kp_max, self.kd_max = lim.kp_max, lim.kd_max

        def inside(code: int) -> bool:
            q = joint.to_joint(uint_to_float(code, -lim.p_max, lim.p_max, P_BITS))
            return 0 <= code <= 0xFFFF and joint.lower <= q <= joint.upper

        # Decoding is monotonic in the code: search a few codes around each limit's code.
        a, b = sorted(self._raw_p_code(q) for q in (joint.lower, joint.upper))
        lo = next((c for c in range(a - 2, a + 3) if inside(c)), None)
        hi = next((c for c in range(b + 2, b - 3, -1) if inside(c)), None)
        if lo is None or hi is None or lo > hi:
            raise ValueError(f"joint {joint.name!r}: limits narrower than one position code")
        self.p_lo, self.p_hi = lo, hi

    def _raw_p_code(self, q: float) -> int:
        return int((self.sign * (q - self.zero) + self.p_max) * _P_CODES / self.p_span)

    def frame(self, q: float, v: float, kp: float, kd: float, t: float) -> bytes:
        """Command frame for joint position ``q`` [rad], velocity ``v`` [rad/s], gains
        ``kp`` [N·m/rad] / ``kd`` [N·m·s/rad] and feed-forward torque ``t`` [N·m]."""
        s = self.sign
        if q < self.lower:  # clamping q first keeps huge values finite in the scaling
            q = self.lower
        elif q > self.upper:
            q = self.upper
        p = int((s * (q - self.zero) + self.p_max) * _P_CODES / self.p_span)
        if p < self.p_lo:
            p = self.p_lo
        elif p > self.p_hi:
            p = self.p_hi
        m, x = self.v_max, s * v
        if x < -m:
            x = -m
        elif x > m:
            x = m
        word = (p << 48) | (int((x + m) * _V_CODES / self.v_span) << 36)
        m = self.kp_max
        kp = 0.0 if kp < 0.0 else m if kp > m else kp
        word |= int(kp * _KP_CODES / m) << 24
        m = self.kd_max
        kd = 0.0 if kd < 0.0 else m if kd > m else kd
        word |= int(kd * _KD_CODES / m) << 12
        m, x = self.t_max, s * t
        if x < -m:
            x = -m
        elif x > m:
            x = m
        t_code = int((x + m) * _T_CODES / self.t_span)
        if 0xFFC <= t_code <= 0xFFE and word == _ALL_MAX_BUT_TORQUE:
            t_code = _T_CODE_BELOW_SPECIAL
        return (word | t_code).to_bytes(8, "big")


def unpack_command(limits: MotorLimits, data: bytes) -> MitCommand:
    """Decode a command frame as the firmware's ``unpack_cmd`` does (the motor side)."""
    if len(data) != COMMAND_LENGTH:
        raise ValueError(f"an MIT command has {COMMAND_LENGTH} bytes, got {len(data)}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(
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


def unpack_reply(limits: MotorLimits, data: bytes) -> MitReply:
    """Decode a 6- or 8-byte reply frame, spec-literal (the reference for
    :class:`ReplyDecoder`); other lengths raise ``ValueError``."""
    if len(data) not in REPLY_LENGTHS:
        raise ValueError(f"an MIT reply has 6 or 8 bytes, got {len(data)}")
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    long_form = len(data) == 8
    return MitReply(
        can_id=data[0],
        position_code=p,
        position=uint_to_float(p, -limits.p_max, limits.p_max, P_BITS),
        velocity=uint_to_float(v, -limits.v_max, limits.v_max, V_BITS),
        torque=uint_to_float(t, -limits.t_max, limits.t_max, T_BITS),
        temperature=data[6] if long_form else None,
        error_code=data[7] if long_form else None,
    )


class ReplyDecoder:
    """The reply frames of one motor → its latest state in joint units: the driver's fast
    path.

    Each :meth:`decode` gives the values of :func:`unpack_reply` followed by the joint
    mapping (``joint.to_joint`` of the position, ``joint.sign ·`` velocity and torque), to
    the last bits of rounding: every field is one multiply-add, ``code · a + b``, with the
    firmware's scale and the joint mapping folded into ``a`` and ``b`` (the reference
    rounds four times, this twice; both are within an ulp or two of the exact value). The
    16-bit position field wraps at ±P_MAX (docs/ref/mit-can.md §1 "Wrap-around"), so the
    position is decoded from the code unwrapped across replies, each step taken the
    shorter way round (the motor must move less than half the range between replies).
    The state lives in attributes: one call per reply, nothing allocated but the floats.
    A frame of another length than ``joint.reply_length`` is refused, and changes nothing.
    """

    __slots__ = (
        "_a_p",
        "_a_t",
        "_a_v",
        "_b_p",
        "_b_t",
        "_b_v",
        "_long",
        "_raw",
        "_turns",
        "error_code",
        "position",
        "temperature",
        "torque",
        "velocity",
    )

    def __init__(self, joint: MotorJoint) -> None:
        lim, s = joint.motor_limits, joint.sign
        # joint = zero + s · (code · span / (2^bits − 1) − max) = code · a + b, per field.
        self._a_p = s * (lim.p_max - -lim.p_max) / _P_CODES
        self._b_p = joint.zero_offset - s * lim.p_max
        self._a_v = s * (lim.v_max - -lim.v_max) / _V_CODES
        self._b_v = -s * lim.v_max
        self._a_t = s * (lim.t_max - -lim.t_max) / _T_CODES
        self._b_t = -s * lim.t_max
        self._long = joint.reply_length == 8
        self.position = math.nan  # [rad], unwrapped; NaN until a reply (or after forget)
        self.velocity = math.nan  # [rad/s]
        self.torque = math.nan  # [N·m]
        self.temperature: int | None = None  # [°C], 8-byte replies only
        self.error_code = 0  # 8-byte replies only
        self.forget_position()

    def forget_position(self) -> None:
        """Restart unwrapping, e.g. after the motor's zero moved."""
        # Unwrapped code = raw + _turns (a multiple of 2^16). Against a previous raw code of
        # 0x8000 no first code is more than half the range away: it is taken as it is.
        self._raw = 0x8000  # the latest raw 16-bit position code
        self._turns = 0
        self.position = math.nan

    def decode(self, data: bytes | bytearray) -> bool:
        """Take one reply into the attributes; False if its length is not the joint's."""
        # One unpacking of the frame instead of eight indexings (a fifth of the time); it
        # also checks the length, raising before it assigns anything.
        try:
            if self._long:
                _, p_hi, p_lo, v_hi, v_lo_t_hi, t_lo, self.temperature, self.error_code = data
            else:
                _, p_hi, p_lo, v_hi, v_lo_t_hi, t_lo = data
        except ValueError:
            return False
        raw = (p_hi << 8) | p_lo
        step = raw - self._raw
        self._raw = raw
        if step >= 0x8000:  # the shorter way round is down, through the wrap
            self._turns -= 0x10000
        elif step < -0x8000:
            self._turns += 0x10000
        self.position = (raw + self._turns) * self._a_p + self._b_p
        self.velocity = ((v_hi << 4) | (v_lo_t_hi >> 4)) * self._a_v + self._b_v
        self.torque = (((v_lo_t_hi & 0xF) << 8) | t_lo) * self._a_t + self._b_t
        return True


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
