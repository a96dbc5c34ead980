"""The driver's fast codec is the spec-literal one (issue 13, docs/ref/mit-can.md §1).

:class:`CommandEncoder` must send exactly the bytes of :func:`pack_joint_command`, for any
joint and any input: out of range, infinite, on a code boundary or NaN. :class:`ReplyDecoder`
must read the values of :func:`unpack_reply` plus the joint mapping, to the rounding.
"""

from __future__ import annotations

import functools
import itertools
import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.mit_can.codec import (
    P_BITS,
    CommandEncoder,
    ReplyDecoder,
    pack_joint_command,
    pack_reply,
    position_code_band,
    uint_to_float,
    unpack_command,
    unpack_reply,
)
from drivers.mit_can.models import MODELS, MotorJoint


@st.composite
def joints(draw: st.DrawFn) -> MotorJoint:
    """Any valid joint: every model's ranges, either sign, limits anywhere in ±12 rad motor."""
    model = draw(st.sampled_from(sorted(MODELS)))
    length = draw(st.sampled_from([6, 8]))
    if draw(st.booleans()):  # the full motor range, where the band touches codes 0 and 65535
        return MotorJoint(1, "full", -12.5, 12.5, kp=0.0, kd=0.0, model=model, reply_length=length)
    zero = draw(st.floats(-3, 3))
    lower = draw(st.floats(-6, 6))
    width = draw(st.floats(0.01, 3))
    sign = draw(st.sampled_from([1, -1]))
    return MotorJoint(
        2,
        "j",
        lower,
        lower + width,
        kp=0.0,
        kd=0.0,
        model=model,
        sign=sign,
        zero_offset=zero,
        reply_length=length,
    )


@functools.cache
def near_codes(scale: float, bits: int) -> st.SearchStrategy[float]:
    """Values on and one ulp either side of the decoded codes of a ±``scale`` field: where
    a rounding difference between two encoders changes the truncated code."""
    code = st.integers(-2, (1 << bits) + 1)
    exact = code.map(lambda c: uint_to_float(c, -scale, scale, bits))
    return st.one_of(
        exact,
        exact.map(lambda x: math.nextafter(x, math.inf)),
        exact.map(lambda x: math.nextafter(x, -math.inf)),
    )


@functools.cache
def anything(scale: float, bits: int) -> st.SearchStrategy[float]:
    """In range, out of range, ±inf, near code boundaries; NaN only where asked."""
    return st.one_of(
        st.floats(-1.2 * scale, 1.2 * scale),
        st.floats(allow_nan=False),
        near_codes(scale, bits),
    )


Targets = tuple[float, float, float, float, float]


@functools.cache
def targets(joint: MotorJoint) -> st.SearchStrategy[Targets]:
    """(q, v, kp, kd, t) for ``joint``: q in joint units, the limits themselves included."""
    lim = joint.motor_limits
    return st.tuples(
        st.one_of(
            anything(lim.p_max, P_BITS).map(joint.to_joint),
            st.sampled_from([joint.lower, joint.upper]),
        ),
        anything(lim.v_max, 12),
        anything(lim.kp_max / 2, 12).map(lambda x: x + lim.kp_max / 2),
        anything(lim.kd_max / 2, 12).map(lambda x: x + lim.kd_max / 2),
        anything(lim.t_max, 12),
    )


def _reference(joint: MotorJoint, args: Targets) -> bytes:
    q, v, kp, kd, t = args
    return pack_joint_command(joint, position=q, velocity=v, kp=kp, kd=kd, torque=t)


@settings(deadline=None)  # the reference band decodes 65 536 codes per joint
@given(data=st.data(), joint=joints())
def test_command_encoder_is_byte_identical_to_the_reference(
    data: st.DataObject, joint: MotorJoint
) -> None:
    encoder = CommandEncoder(joint)
    assert (encoder.p_lo, encoder.p_hi) == position_code_band(joint)
    for _ in range(5):
        args = data.draw(targets(joint))
        assert encoder.frame(*args) == _reference(joint, args), args


def test_command_encoder_matches_the_reference_on_a_random_sweep() -> None:
    """Many more inputs than hypothesis draws: 20 joints × 3000 targets, a third of them
    within an ulp of a code boundary, a tenth beyond the ranges or infinite."""
    rng = random.Random(13)

    def value(scale: float, bits: int, offset: float = 0.0) -> float:
        kind = rng.random()
        if kind < 0.35:
            code = rng.randrange(-2, (1 << bits) + 2)
            x = uint_to_float(code, -scale, scale, bits)
            return offset + rng.choice((x, math.nextafter(x, 1e400), math.nextafter(x, -1e400)))
        if kind < 0.45:
            return rng.choice((math.inf, -math.inf, 1e300, -1e300, offset + 1.5 * scale))
        return offset + rng.uniform(-1.1 * scale, 1.1 * scale)

    for k in range(20):
        zero, lower = rng.uniform(-3, 3), rng.uniform(-6, 6)
        joint = MotorJoint(
            2,
            "j",
            lower,
            lower + rng.uniform(0.01, 3),
            kp=0.0,
            kd=0.0,
            model=rng.choice(sorted(MODELS)),
            sign=rng.choice((1, -1)),
            zero_offset=zero,
        )
        lim = joint.motor_limits
        encoder = CommandEncoder(joint)
        for _ in range(3000):
            args = (
                joint.to_joint(value(lim.p_max, 16)),
                value(lim.v_max, 12),
                value(lim.kp_max / 2, 12, lim.kp_max / 2),
                value(lim.kd_max / 2, 12, lim.kd_max / 2),
                value(lim.t_max, 12),
            )
            assert encoder.frame(*args) == _reference(joint, args), (k, joint, args)


@settings(max_examples=30, deadline=None)
@given(data=st.data(), joint=joints(), field=st.integers(0, 4))
def test_nan_raises_value_error_in_both_encoders(
    data: st.DataObject, joint: MotorJoint, field: int
) -> None:
    drawn = list(data.draw(targets(joint)))
    drawn[field] = math.nan
    args: Targets = tuple(drawn)  # type: ignore[assignment]
    with pytest.raises(ValueError):
        CommandEncoder(joint).frame(*args)
    with pytest.raises(ValueError, match="NaN"):
        _reference(joint, args)


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(data=st.data(), joint=joints())
def test_command_round_trips_within_one_code(data: st.DataObject, joint: MotorJoint) -> None:
    lim, s = joint.motor_limits, joint.sign
    lsb_p = 2 * lim.p_max / 65535
    encoder = CommandEncoder(joint)
    for _ in range(5):
        q, v, kp, kd, t = data.draw(targets(joint))
        cmd = unpack_command(lim, encoder.frame(q, v, kp, kd, t))  # as the motor reads it
        sent = joint.to_joint(cmd.position)
        assert joint.lower <= sent <= joint.upper
        assert abs(sent - min(max(q, joint.lower), joint.upper)) <= lsb_p * 1.001
        for got, want, span in (
            (s * cmd.velocity, s * min(max(s * v, -lim.v_max), lim.v_max), 2 * lim.v_max),
            (cmd.kp, min(max(kp, 0.0), lim.kp_max), lim.kp_max),
            (cmd.kd, min(max(kd, 0.0), lim.kd_max), lim.kd_max),
            # 4 codes: the special-frame guard lowers an all-maximum torque by up to 3
            (s * cmd.torque, s * min(max(s * t, -lim.t_max), lim.t_max), 4 * 2 * lim.t_max),
        ):
            assert abs(got - want) <= span / 4095 * 1.001


def test_limits_narrower_than_one_code_are_refused_by_both() -> None:
    p_max = MODELS["AK80-9"].p_max
    low, high = (uint_to_float(c, -p_max, p_max, P_BITS) for c in (40000, 40001))
    joint = MotorJoint(1, "slit", low + 1e-9, high - 1e-9, kp=0.0, kd=0.0)
    with pytest.raises(ValueError, match="'slit': limits narrower than one position code"):
        CommandEncoder(joint)
    with pytest.raises(ValueError, match="'slit': limits narrower than one position code"):
        position_code_band(joint)


def _unwrap(raws: list[int]) -> list[int]:
    """The spec of unwrapping: each step between replies is the shorter way round."""
    codes = [raws[0]]
    for before, raw in itertools.pairwise(raws):
        step = (raw - before) % 65536
        codes.append(codes[-1] + (step - 65536 if step >= 32768 else step))
    return codes


def _close(fast: float, ref: float, scale: float) -> bool:
    """Equal but for rounding: either form rounds at most four times, each time by at most
    half an ulp of a value no larger than ``scale`` (the field's range plus the result)."""
    return abs(fast - ref) <= 4 * math.ulp(scale + abs(ref))


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(
    joint=joints(),
    frames=st.lists(
        st.tuples(
            st.integers(0, 65535),
            st.integers(0, 4095),
            st.integers(0, 4095),
            st.integers(0, 255),
            st.integers(0, 255),
        ),
        min_size=1,
        max_size=30,
    ),
)
def test_reply_decoder_gives_the_reference_values(
    joint: MotorJoint, frames: list[tuple[int, int, int, int, int]]
) -> None:
    lim, s = joint.motor_limits, joint.sign
    decoder = ReplyDecoder(joint)
    codes = _unwrap([p for p, *_ in frames])
    for (p, v, t, temp, err), code in zip(frames, codes, strict=True):
        data = bytes(
            (joint.can_id, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF)
        ) + (bytes((temp, err)) if joint.reply_length == 8 else b"")
        assert decoder.decode(data)
        ref = unpack_reply(lim, data)
        want = joint.to_joint(uint_to_float(code, -lim.p_max, lim.p_max, 16))  # unwrapped
        assert _close(decoder.position, want, lim.p_max + abs(joint.zero_offset))
        if code == p:
            assert want == joint.to_joint(ref.position)
        assert _close(decoder.velocity, s * ref.velocity, lim.v_max)
        assert _close(decoder.torque, s * ref.torque, lim.t_max)
        if joint.reply_length == 8:
            assert (decoder.temperature, decoder.error_code) == (ref.temperature, ref.error_code)
    decoder.forget_position()
    assert math.isnan(decoder.position)


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(
    joint=joints(),
    before=st.lists(st.integers(0, 65535), min_size=1, max_size=8),
    first=st.integers(0, 65535),
)
def test_after_forget_position_the_next_reply_is_taken_as_it_is(
    joint: MotorJoint, before: list[int], first: int
) -> None:
    """Unwrapping restarts: whatever the codes before (wrapped any number of times), the
    first reply after ``forget_position`` decodes as it would on a new decoder."""

    def frame(p: int) -> bytes:
        return bytes((joint.can_id, p >> 8, p & 0xFF, 0x80, 0x08, 0x00, 30, 0))[
            : joint.reply_length
        ]

    used, fresh = ReplyDecoder(joint), ReplyDecoder(joint)
    for p in before:
        assert used.decode(frame(p))
    used.forget_position()
    assert math.isnan(used.position)
    assert used.decode(frame(first)) and fresh.decode(frame(first))
    assert used.position == fresh.position


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(joint=joints(), length=st.integers(0, 12))
def test_a_reply_of_the_wrong_length_is_refused_and_changes_nothing(
    joint: MotorJoint, length: int
) -> None:
    lim = joint.motor_limits
    decoder = ReplyDecoder(joint)
    decoder.decode(
        pack_reply(lim, joint.can_id, 1.0, 2.0, 3.0, temperature=30, error_code=0)[
            : joint.reply_length
        ]
    )
    before = (decoder.position, decoder.velocity, decoder.torque, decoder.temperature)
    accepted = decoder.decode(bytes(range(7, 7 + length)))
    assert accepted == (length == joint.reply_length)
    if not accepted:
        assert (decoder.position, decoder.velocity, decoder.torque, decoder.temperature) == before


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(
    joint=joints(),
    p=st.floats(-12.4, 12.4),
    v=st.floats(-1.0, 1.0),
    t=st.floats(-1.0, 1.0),
)
def test_reply_round_trips_within_one_code(joint: MotorJoint, p: float, v: float, t: float) -> None:
    lim = joint.motor_limits
    decoder = ReplyDecoder(joint)
    vel, tau = v * lim.v_max, t * lim.t_max
    reply = pack_reply(lim, joint.can_id, p, vel, tau, temperature=30, error_code=0)
    assert decoder.decode(reply[: joint.reply_length])
    assert abs(decoder.position - joint.to_joint(p)) <= 2 * lim.p_max / 65535 * 1.001
    assert abs(decoder.velocity - joint.sign * vel) <= 2 * lim.v_max / 4095 * 1.001
    assert abs(decoder.torque - joint.sign * tau) <= 2 * lim.t_max / 4095 * 1.001
    if joint.reply_length == 8:
        assert (decoder.temperature, decoder.error_code) == (30, 0)
