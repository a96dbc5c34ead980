"""The stream parser: every valid frame recovered from noise, nothing else, any chunking."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.lx224.wire import (
    BROADCAST_ID,
    HEADER,
    MAX_PARAMS,
    Frame,
    checksum,
    parse_frames,
)

frames = st.builds(
    Frame,
    servo_id=st.integers(0, BROADCAST_ID),
    command=st.integers(0, 255),
    params=st.binary(max_size=MAX_PARAMS),
)
# Noise that cannot form a header: bytes other than 0x55.
noise = st.binary(max_size=12).map(lambda b: bytes(x for x in b if x != 0x55))


@st.composite
def corrupted(draw: st.DrawFn) -> bytes:
    """A frame-shaped run of bytes that must be rejected: bad checksum or bad Length/ID."""
    body = draw(st.lists(st.integers(0, 255).filter(lambda x: x != 0x55), min_size=3, max_size=7))
    kind = draw(st.sampled_from(["checksum", "length", "id"]))
    if kind == "checksum":
        body[1] = len(body)
        good = checksum(bytes(body))
        bad = (good + draw(st.integers(1, 255))) & 0xFF
        # Neither a header byte nor, after avoiding one, the right checksum (bad ^ 1 was:
        # the generator once made a valid frame and called it corrupted).
        tail = bytes([next(c for c in (bad, bad ^ 1, bad ^ 2) if c not in (0x55, good))])
        return HEADER + bytes(body) + tail
    if kind == "length":
        body[1] = draw(st.sampled_from([0, 1, 2, 8, 9, 0x40, 0xFF]))
    else:
        body[0] = 0xFF
    return HEADER + bytes(body)


def _parse_in_chunks(stream: bytes, cuts: list[int]) -> tuple[list[Frame], int]:
    """Feed ``stream`` as a driver would: append each chunk, parse, drop what is consumed."""
    buffer = bytearray()
    found: list[Frame] = []
    errors = 0
    previous = 0
    for cut in [*sorted(cuts), len(stream)]:
        buffer += stream[previous:cut]
        previous = max(previous, cut)
        result = parse_frames(buffer)
        found += result.frames
        errors += result.checksum_errors
        del buffer[: result.consumed]
    return found, errors


@settings(max_examples=300, deadline=None)
@given(
    pieces=st.lists(st.tuples(noise, st.one_of(frames, corrupted())), max_size=10),
    trailing=noise,
    cuts=st.lists(st.integers(0, 200), max_size=6),
)
def test_every_valid_frame_is_recovered_and_nothing_else(
    pieces: list[tuple[bytes, Frame | bytes]], trailing: bytes, cuts: list[int]
) -> None:
    stream = b""
    expected: list[Frame] = []
    bad = 0
    for gap, item in pieces:
        stream += gap
        if isinstance(item, Frame):
            stream += item.encode()
            expected.append(item)
        else:
            stream += item
            bad += 3 <= item[3] <= 7 and item[2] != 0xFF and len(item) == item[3] + 3
    stream += trailing
    found, errors = _parse_in_chunks(stream, [c for c in cuts if c <= len(stream)])
    assert found == expected
    assert errors == bad


@settings(max_examples=300, deadline=None)
@given(
    data=st.binary(max_size=200),
    header_at=st.lists(st.integers(0, 199), max_size=8),
    cuts=st.lists(st.integers(0, 200), max_size=6),
)
def test_any_byte_sequence_is_survived_and_only_valid_frames_come_out(
    data: bytes, header_at: list[int], cuts: list[int]
) -> None:
    raw = bytearray(data)
    for i in header_at:  # make headers common so the resync paths are exercised
        raw[i : i + 2] = HEADER
    stream = bytes(raw[: len(data)])
    whole = parse_frames(stream)
    assert 0 <= whole.consumed <= len(stream)
    for frame, end in zip(whole.frames, whole.ends, strict=True):
        assert stream[end - frame.length - 3 : end] == frame.encode()
    chunked, errors = _parse_in_chunks(stream, [c for c in cuts if c <= len(stream)])
    assert chunked == whole.frames
    assert errors == whole.checksum_errors


def test_resynchronises_inside_a_bad_candidate() -> None:
    good = Frame(0x55, 28, b"\x55\x55").encode()  # 0x55 in the ID and the parameters
    stream = b"\x55\x55\x01\x05\x1c\x00" + good + b"\x00\x55"
    result = parse_frames(stream)
    assert result.frames == [Frame(0x55, 28, b"\x55\x55")]
    assert result.consumed == len(stream) - 1, "a trailing 0x55 may start the next header"


def test_partial_frame_waits_for_the_rest() -> None:
    frame = Frame(3, 28, b"\x10\x02").encode()
    first = parse_frames(b"\x00\x00" + frame[:5])
    assert first.frames == [] and first.consumed == 2 and first.discarded == 2
    rest = parse_frames(frame[:5] + frame[5:])
    assert rest.frames == [Frame(3, 28, b"\x10\x02")]


def test_impossible_length_is_rejected_without_waiting() -> None:
    result = parse_frames(b"\x55\x55\x01\x40\x1c")
    assert result.frames == [] and result.consumed == 5
