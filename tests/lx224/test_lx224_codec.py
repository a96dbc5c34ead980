"""LX protocol codec: golden vectors from the vendor documentation, every command both ways."""

from __future__ import annotations

import pytest

from drivers.lx224.protocol import (
    SPECS,
    LxCommand,
    Message,
    answers,
    decode_reply,
    decode_request,
    deg_to_units,
    encode_reply,
    encode_request,
    reply_length,
    units_to_deg,
)
from drivers.lx224.wire import BROADCAST_ID, Frame, checksum, parse_frames

GOLDEN = [
    # [P] worked example and [EX] official examples (docs/ref/lx224hv.md §1).
    ("55 55 01 07 01 F4 01 E8 03 16", 1, LxCommand.MOVE_TIME_WRITE, (500, 1000)),
    ("55 55 01 07 01 E8 03 D0 07 34", 1, LxCommand.MOVE_TIME_WRITE, (1000, 2000)),
    ("55 55 01 07 01 F4 01 D0 07 2A", 1, LxCommand.MOVE_TIME_WRITE, (500, 2000)),
    ("55 55 01 03 1C DF", 1, LxCommand.POS_READ, ()),
    ("55 55 FE 03 0B F3", BROADCAST_ID, LxCommand.MOVE_START, ()),
    ("55 55 FE 03 0E F0", BROADCAST_ID, LxCommand.ID_READ, ()),
]


@pytest.mark.parametrize(("hexbytes", "servo_id", "command", "values"), GOLDEN)
def test_golden_request_bytes(
    hexbytes: str, servo_id: int, command: LxCommand, values: tuple[int, ...]
) -> None:
    wire = bytes.fromhex(hexbytes)
    assert encode_request(servo_id, command, *values) == wire
    frame = parse_frames(wire).frames
    assert frame == [Frame(servo_id, int(command), wire[5:-1])]
    assert decode_request(frame[0]) == Message(servo_id, command, values)


def test_checksum_excludes_header_and_inverts_the_low_byte() -> None:
    assert checksum(bytes.fromhex("01 07 01 F4 01 E8 03")) == 0x16
    assert checksum(b"") == 0xFF


def _sample(values_of: tuple[tuple[int, int], ...], pick: int) -> tuple[int, ...]:
    return tuple((lo, hi, (lo + hi) // 2)[pick] for lo, hi in values_of)


@pytest.mark.parametrize("command", list(LxCommand))
@pytest.mark.parametrize("pick", [0, 1, 2])
def test_every_command_round_trips_both_ways(command: LxCommand, pick: int) -> None:
    spec = SPECS[command]
    ranges = tuple((f.lo, f.hi) for f in spec.request.fields)
    values = _sample(ranges, pick)
    if spec.request.ordered:
        values = (ranges[0][0], ranges[1][1])
    request = encode_request(7, command, *values)
    assert request[3] == spec.request.length
    (frame,) = parse_frames(request).frames
    assert decode_request(frame) == Message(7, command, values)
    assert decode_reply(frame) is None, "a request must never decode as a reply"
    if spec.reply is None:
        assert not answers(command, 7)
        with pytest.raises(ValueError, match="no reply"):
            encode_reply(7, command)
        return
    reply_values = _sample(tuple((f.lo, f.hi) for f in spec.reply.fields), pick)
    reply = encode_reply(7, command, *reply_values)
    assert reply[3] == reply_length(command) >= 4
    (rframe,) = parse_frames(reply).frames
    assert decode_reply(rframe) == Message(7, command, reply_values)


def test_signed_fields_are_twos_complement_little_endian() -> None:
    reply = encode_reply(1, LxCommand.POS_READ, -12)
    assert reply[5:7] == bytes.fromhex("F4 FF")
    (frame,) = parse_frames(reply).frames
    assert decode_reply(frame) == Message(1, LxCommand.POS_READ, (-12,))
    assert encode_request(2, LxCommand.ANGLE_OFFSET_ADJUST, -125)[5] == 0x83
    motor = encode_request(3, LxCommand.OR_MOTOR_MODE_WRITE, 1, 0, -1000)
    assert motor[5:9] == bytes.fromhex("01 00 18 FC")


def test_echoed_read_request_is_filtered_by_length() -> None:
    # The parser trap of docs/ref/lx224hv.md §3: same ID, Cmd and a valid checksum, Length 3.
    (echo,) = parse_frames(encode_request(1, LxCommand.POS_READ)).frames
    assert echo.length == 3
    assert decode_reply(echo) is None


def test_broadcast_rules() -> None:
    assert answers(LxCommand.ID_READ, BROADCAST_ID)
    assert not answers(LxCommand.POS_READ, BROADCAST_ID)
    assert answers(LxCommand.POS_READ, 1)
    assert not answers(LxCommand.MOVE_TIME_WRITE, 1)
    with pytest.raises(ValueError, match="broadcast"):
        encode_request(BROADCAST_ID, LxCommand.POS_READ)
    # A reply never comes from the broadcast ID.
    assert decode_reply(Frame(BROADCAST_ID, int(LxCommand.POS_READ), b"\x00\x00")) is None


@pytest.mark.parametrize(
    ("command", "values", "message"),
    [
        (LxCommand.MOVE_TIME_WRITE, (1001, 0), "position"),
        (LxCommand.MOVE_TIME_WRITE, (0, 30001), "time_ms"),
        (LxCommand.MOVE_TIME_WRITE, (500,), "expected 2 values"),
        (LxCommand.ID_WRITE, (254,), "new_id"),
        (LxCommand.ANGLE_OFFSET_ADJUST, (126,), "offset"),
        (LxCommand.ANGLE_LIMIT_WRITE, (600, 400), "below"),
        (LxCommand.VIN_LIMIT_WRITE, (4000, 12000), "min_mv"),
        (LxCommand.TEMP_MAX_LIMIT_WRITE, (101,), "max_c"),
        (LxCommand.LED_ERROR_WRITE, (8,), "mask"),
        (LxCommand.POS_READ, (1,), "expected 0 values"),
    ],
)
def test_bad_values_are_refused_with_the_field_name(
    command: LxCommand, values: tuple[int, ...], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        encode_request(1, command, *values)


def test_servo_ignores_wrong_length_or_out_of_range_requests() -> None:
    # ID_READ with a stray parameter gets no reply on a real LX-224HV (docs/ref/lx224hv.md §1).
    assert decode_request(Frame(BROADCAST_ID, int(LxCommand.ID_READ), b"\x01")) is None
    assert decode_request(Frame(1, int(LxCommand.MOVE_TIME_WRITE), b"\xff\x03\x00\x00")) is None
    assert decode_request(Frame(1, 3, b"")) is None  # no command 3
    assert decode_reply(Frame(1, 3, b"\x00")) is None


def test_frame_refuses_impossible_fields() -> None:
    with pytest.raises(ValueError, match="servo ID"):
        Frame(255, 1)
    with pytest.raises(ValueError, match="at most 4"):
        Frame(1, 1, b"12345")


def test_units() -> None:
    assert units_to_deg(500) == 0.0
    assert units_to_deg(1000) == pytest.approx(120.0)
    assert deg_to_units(-120.0) == pytest.approx(0.0)
