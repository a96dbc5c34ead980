"""The MIT wire format, pinned by exact bytes, edges and round trips (docs/ref/mit-can.md §1)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.mit_can.codec import (
    Special,
    encode,
    error_name,
    float_to_uint,
    pack_command,
    pack_command_codes,
    pack_reply,
    parse_special,
    uint_to_float,
    unpack_command,
    unpack_reply,
)
from drivers.mit_can.models import MODELS, MotorLimits

AK80_9 = MODELS["AK80-9"]
LSB_P = 25.0 / 65535
LSB_V = 100.0 / 4095
LSB_T = 36.0 / 4095
LSB_KP = 500.0 / 4095
LSB_KD = 5.0 / 4095


def test_zero_command_is_the_well_known_frame() -> None:
    frame = pack_command(AK80_9, position=0.0, velocity=0.0, kp=0.0, kd=0.0, torque=0.0)
    assert frame == bytes.fromhex("7FFF7FF0000007FF")


def test_full_scale_command_bytes() -> None:
    frame = pack_command(AK80_9, position=12.5, velocity=50.0, kp=500.0, kd=5.0, torque=18.0)
    assert frame == bytes.fromhex("FFFFFFFFFFFFFFFF")  # byte 7 = FF: not a special frame
    frame = pack_command(AK80_9, position=-12.5, velocity=-50.0, kp=0.0, kd=0.0, torque=-18.0)
    assert frame == bytes(8)


def test_field_layout_is_big_endian_bit_packing() -> None:
    assert pack_command_codes(0x1234, 0xABC, 0xDEF, 0x123, 0x456) == bytes.fromhex(
        "1234ABCDEF123456"
    )
    cmd = unpack_command(
        MotorLimits(p_max=65535 / 2, v_max=4095 / 2, t_max=4095 / 2, kp_max=4095, kd_max=4095),
        bytes.fromhex("1234ABCDEF123456"),
    )
    assert round(cmd.position + 65535 / 2) == 0x1234
    assert round(cmd.velocity + 4095 / 2) == 0xABC
    assert (round(cmd.kp), round(cmd.kd), round(cmd.torque + 4095 / 2)) == (0xDEF, 0x123, 0x456)


def test_zero_does_not_encode_exactly() -> None:
    # (x − lo)·(2^n − 1)/span truncates half a code below the middle: 0 decodes slightly < 0.
    cmd = unpack_command(AK80_9, pack_command(AK80_9, position=0, velocity=0, kp=0, kd=0, torque=0))
    assert cmd.torque == pytest.approx(-0.0043956, abs=1e-7)
    assert cmd.position == pytest.approx(-0.00019074, abs=1e-8)
    assert cmd.velocity == pytest.approx(-0.01221, abs=1e-5)
    assert cmd.torque != 0.0 and cmd.position != 0.0


def test_host_clamps_where_the_firmware_would_wrap() -> None:
    assert encode(13.0, -12.5, 12.5, 16) == 0xFFFF
    assert encode(-1e9, -12.5, 12.5, 16) == 0
    # Unclamped, 13 rad is code 66 845, whose low 16 bits decode near −12 rad.
    assert float_to_uint(13.0, -12.5, 12.5, 16) > 0xFFFF
    wrapped = unpack_reply(AK80_9, pack_reply(AK80_9, 1, 13.0, 0.0, 0.0))
    assert wrapped.position == pytest.approx(13.0 - 25.0 - LSB_P, abs=2 * LSB_P)
    cmd = unpack_command(
        AK80_9, pack_command(AK80_9, position=99, velocity=-99, kp=1e4, kd=-3, torque=1e3)
    )
    assert cmd.position == 12.5 and cmd.velocity == -50.0
    assert cmd.kp == 500.0 and cmd.kd == 0.0 and cmd.torque == 18.0


def test_nan_cannot_be_encoded() -> None:
    with pytest.raises(ValueError, match="NaN"):
        pack_command(AK80_9, position=math.nan, velocity=0, kp=0, kd=0, torque=0)


def test_reply_bytes_six_and_eight() -> None:
    six = pack_reply(AK80_9, 1, 0.0, 0.0, 0.0)
    assert six == bytes.fromhex("017FFF7FF7FF")
    eight = pack_reply(AK80_9, 3, 0.0, 0.0, 0.0, temperature=41, error_code=2)
    assert eight == bytes.fromhex("037FFF7FF7FF2902")
    reply = unpack_reply(AK80_9, eight)
    assert (reply.can_id, reply.temperature, reply.error_code) == (3, 41, 2)
    assert reply.position_code == 0x7FFF
    assert unpack_reply(AK80_9, six).temperature is None
    assert error_name(2) == "over-current" and error_name(9) == "unknown error 9"


def test_bad_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="6 or 8 bytes, got 7"):
        unpack_reply(AK80_9, bytes(7))
    with pytest.raises(ValueError, match="8 bytes, got 6"):
        unpack_command(AK80_9, bytes(6))
    with pytest.raises(ValueError, match="both"):
        pack_reply(AK80_9, 1, 0.0, 0.0, 0.0, temperature=30)


def test_special_frames() -> None:
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFC")) is Special.ENTER_MOTOR_MODE
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFD")) is Special.EXIT_MOTOR_MODE
    assert parse_special(bytes.fromhex("FFFFFFFFFFFFFFFE")) is Special.SET_ZERO
    for data in ("FFFFFFFFFFFFFFFB", "FFFFFFFFFFFFFFFF", "FFFFFFFFFFFFFC", "7FFF7FF0000007FF"):
        assert parse_special(bytes.fromhex(data)) is None


@pytest.mark.parametrize("t_code", [0xFFC, 0xFFD, 0xFFE])
def test_a_command_never_reads_as_a_special_frame(t_code: int) -> None:
    torque = uint_to_float(t_code, -18.0, 18.0, 12) + 1e-9
    frame = pack_command(AK80_9, position=12.5, velocity=50, kp=500, kd=5, torque=torque)
    assert parse_special(frame) is None
    assert unpack_command(AK80_9, frame).torque == pytest.approx(torque, abs=3 * LSB_T + 1e-9)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(
    p=st.floats(-12.5, 12.5),
    v=st.floats(-50, 50),
    kp=st.floats(0, 500),
    kd=st.floats(0, 5),
    t=st.floats(-18, 18),
)
def test_command_round_trip_within_one_lsb_truncating_down(
    p: float, v: float, kp: float, kd: float, t: float
) -> None:
    cmd = unpack_command(
        AK80_9, pack_command(AK80_9, position=p, velocity=v, kp=kp, kd=kd, torque=t)
    )
    for got, want, lsb in (
        (cmd.position, p, LSB_P),
        (cmd.velocity, v, LSB_V),
        (cmd.kp, kp, LSB_KP),
        (cmd.kd, kd, LSB_KD),
    ):
        assert want - lsb - 1e-9 <= got <= want + 1e-9
    assert abs(cmd.torque - t) <= 4 * LSB_T  # incl. the special-frame guard's 3 LSB


@given(p=finite, v=finite, t=finite)
def test_any_finite_command_encodes_inside_the_ranges(p: float, v: float, t: float) -> None:
    cmd = unpack_command(AK80_9, pack_command(AK80_9, position=p, velocity=v, kp=p, kd=v, torque=t))
    assert -12.5 <= cmd.position <= 12.5 and -50 <= cmd.velocity <= 50
    assert 0 <= cmd.kp <= 500 and 0 <= cmd.kd <= 5 and -18 <= cmd.torque <= 18


@given(
    can_id=st.integers(0, 127),
    p=st.floats(-12.5, 12.5),
    v=st.floats(-50, 50),
    t=st.floats(-18, 18),
    temp=st.integers(0, 255),
    err=st.integers(0, 255),
)
def test_reply_round_trip(
    can_id: int, p: float, v: float, t: float, *, temp: int, err: int
) -> None:
    reply = unpack_reply(
        AK80_9, pack_reply(AK80_9, can_id, p, v, t, temperature=temp, error_code=err)
    )
    assert reply.can_id == can_id and (reply.temperature, reply.error_code) == (temp, err)
    assert abs(reply.position - p) <= LSB_P + 1e-9
    assert abs(reply.velocity - v) <= LSB_V + 1e-9
    assert abs(reply.torque - t) <= LSB_T + 1e-9
