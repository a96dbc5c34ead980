"""Both parsers on fuzzed streams: valid frames buried in garbage are all recovered, in
order, however the stream is cut into reads, and nothing else comes out.

"Nothing else" needs care: random garbage can itself contain a checksum-valid frame
(about one header in 256), and then no parser could tell it from a real one. So each
stream is first checked for ambiguity by brute force, independently of the parser: a
valid frame may start only where a real frame was put. Streams that fail that check are
discarded by ``assume``; for all others the parser must return exactly the real frames.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from drivers.imu import bno08x_rvc as rvc
from drivers.imu import witmotion as wit
from drivers.imu.protocol import ParseStats

INT16 = st.integers(-32768, 32767)


@dataclass(frozen=True)
class Codec:
    name: str
    frame_length: int
    parse: Callable[[bytes], tuple[Sequence[object], bytes, ParseStats]]
    valid_at: Callable[[bytes, int], bool]
    decode_at: Callable[[bytes, int], object | None]
    real_frame: st.SearchStrategy[tuple[bytes, object | None]]


def _wit_valid_at(buf: bytes, k: int) -> bool:
    return (
        k + wit.FRAME_LENGTH <= len(buf)
        and buf[k] == 0x55
        and 0x50 <= buf[k + 1] <= 0x5A
        and sum(buf[k : k + 10]) % 256 == buf[k + 10]
    )


def _rvc_valid_at(buf: bytes, k: int) -> bool:
    return (
        k + rvc.FRAME_LENGTH <= len(buf)
        and buf[k] == buf[k + 1] == 0xAA
        and sum(buf[k + 2 : k + 18]) % 256 == buf[k + 18]
    )


def _wit_decode_at(buf: bytes, k: int) -> object | None:
    return wit.decode(buf[k + 1], struct.unpack_from("<4h", buf, k + 2))


def _rvc_decode_at(buf: bytes, k: int) -> object | None:
    counter, yaw, pitch, roll, ax, ay, az = struct.unpack_from("<B6h", buf, k + 2)
    a, g = rvc.ANGLE_LSB, rvc.ACCEL_LSB
    return rvc.RvcFrame(counter, yaw * a, pitch * a, roll * a, ax * g, ay * g, az * g)


@st.composite
def _wit_frame(draw: st.DrawFn) -> tuple[bytes, object | None]:
    kind = draw(st.sampled_from([wit.ACCELERATION, wit.ANGULAR_VELOCITY, wit.ANGLE, wit.MAGNETIC]))
    words = (draw(INT16), draw(INT16), draw(INT16), draw(INT16))
    # Expected meaning straight from the datasheet formulas, not from the parser.
    a, b, c, d = words
    expected: object | None = {
        wit.ACCELERATION: wit.Acceleration(
            a * wit.ACCEL_LSB, b * wit.ACCEL_LSB, c * wit.ACCEL_LSB, d * wit.TEMPERATURE_LSB
        ),
        wit.ANGULAR_VELOCITY: wit.AngularVelocity(
            a * wit.GYRO_LSB, b * wit.GYRO_LSB, c * wit.GYRO_LSB, d * wit.TEMPERATURE_LSB
        ),
        wit.ANGLE: wit.Angle(a * wit.ANGLE_LSB, b * wit.ANGLE_LSB, c * wit.ANGLE_LSB, d),
        wit.MAGNETIC: None,
    }[kind]
    return wit.frame(kind, words), expected


@st.composite
def _rvc_frame(draw: st.DrawFn) -> tuple[bytes, object | None]:
    counter = draw(st.integers(0, 255))
    yaw, pitch, roll = (
        draw(st.integers(-18000, 18000)),
        draw(st.integers(-9000, 9000)),
        draw(st.integers(-18000, 18000)),
    )
    ax, ay, az = draw(INT16), draw(INT16), draw(INT16)
    reserved = draw(st.binary(min_size=3, max_size=3))
    body = struct.pack("<B6h", counter, yaw, pitch, roll, ax, ay, az) + reserved
    wire = b"\xaa\xaa" + body + bytes((sum(body) % 256,))
    lsb_a, lsb_g = rvc.ANGLE_LSB, rvc.ACCEL_LSB
    expected = rvc.RvcFrame(
        counter, yaw * lsb_a, pitch * lsb_a, roll * lsb_a, ax * lsb_g, ay * lsb_g, az * lsb_g
    )
    return wire, expected


CODECS = [
    Codec("witmotion", wit.FRAME_LENGTH, wit.parse, _wit_valid_at, _wit_decode_at, _wit_frame()),
    Codec("bno08x-rvc", rvc.FRAME_LENGTH, rvc.parse, _rvc_valid_at, _rvc_decode_at, _rvc_frame()),
]


@st.composite
def _garbage(draw: st.DrawFn, codec: Codec) -> bytes:
    """Line noise, and the near misses a resync must survive."""
    wire, _ = draw(codec.real_frame)
    cut = draw(st.integers(1, codec.frame_length - 1))
    flip = draw(st.integers(1, 255))
    pieces = [
        draw(st.binary(max_size=30)),  # noise
        wire[:cut],  # a truncated frame
        wire[:-1] + bytes((wire[-1] ^ flip,)),  # a frame with a wrong checksum
        wire[:2],  # a bare header
        bytes(draw(st.lists(st.sampled_from([0x55, 0xAA, 0x53, 0x00]), max_size=8))),
    ]
    return draw(st.sampled_from(pieces))


@st.composite
def _stream(draw: st.DrawFn, codec: Codec) -> tuple[bytes, list[object], int, list[int]]:
    """(stream, expected frames, expected ignored count, real frame offsets)."""
    parts = draw(
        st.lists(
            st.one_of(
                codec.real_frame.map(lambda fe: ("frame", fe)),
                _garbage(codec).map(lambda g: ("junk", (g, None))),
            ),
            max_size=12,
        )
    )
    stream = b""
    expected: list[object] = []
    ignored = 0
    offsets: list[int] = []
    for kind, (data, meaning) in parts:
        if kind == "frame":
            offsets.append(len(stream))
            if meaning is None:
                ignored += 1
            else:
                expected.append(meaning)
        stream += data
    return stream, expected, ignored, offsets


def _unambiguous(codec: Codec, stream: bytes, offsets: list[int]) -> bool:
    valid = [k for k in range(len(stream)) if codec.valid_at(stream, k)]
    return valid == offsets


def _chunked(codec: Codec, stream: bytes, cuts: list[int]) -> tuple[list[object], bytes]:
    frames: list[object] = []
    rest = b""
    start = 0
    for end in [*sorted(cuts), len(stream)]:
        got, rest, _ = codec.parse(rest + stream[start:end])
        frames += got
        start = end
        assert len(rest) < codec.frame_length
    return frames, rest


@pytest.mark.parametrize("codec", CODECS, ids=lambda c: c.name)
@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_embedded_frames_all_recovered_and_no_false_frames(
    codec: Codec, data: st.DataObject
) -> None:
    stream, expected, ignored, offsets = data.draw(_stream(codec))
    assume(_unambiguous(codec, stream, offsets))
    frames, rest, stats = codec.parse(stream)
    assert frames == expected
    assert stats.ignored == ignored
    assert len(rest) < codec.frame_length
    assert stream.endswith(rest)

    cuts = data.draw(st.lists(st.integers(0, len(stream)), max_size=6))
    chunked, chunked_rest = _chunked(codec, stream, cuts)
    assert chunked == expected
    assert chunked_rest == rest


@pytest.mark.parametrize("codec", CODECS, ids=lambda c: c.name)
@settings(max_examples=250, deadline=None)
@given(
    noise=st.one_of(
        st.binary(max_size=200),
        # A small alphabet of header-like bytes makes checksum-valid candidates common.
        st.lists(st.sampled_from([0x55, 0xAA, 0x53, 0x51, 0x00, 0xFF]), max_size=200).map(bytes),
    )
)
def test_any_bytes_parse_without_error_into_only_real_frames(codec: Codec, noise: bytes) -> None:
    frames, rest, stats = codec.parse(noise)
    assert len(rest) < codec.frame_length
    assert noise.endswith(rest)
    valid = [k for k in range(len(noise)) if codec.valid_at(noise, k)]
    # Every frame returned is what a checksum-valid frame at some offset says.
    candidates = [codec.decode_at(noise, k) for k in valid]
    assert all(frame in candidates for frame in frames)
    assert len(frames) + stats.ignored <= len(valid)


@pytest.mark.parametrize("codec", CODECS, ids=lambda c: c.name)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_encode_parse_round_trip_is_byte_exact(codec: Codec, data: st.DataObject) -> None:
    wire, expected = data.draw(codec.real_frame)
    frames, rest, _ = codec.parse(wire)
    assert rest == b""
    if expected is None:
        assert frames == []
        return
    assert frames == [expected]
    encode = wit.encode if codec.name == "witmotion" else rvc.encode
    reencoded = encode(frames[0])
    if codec.name == "bno08x-rvc":
        # encode writes zeros in the reserved bytes; compare the meaningful ones.
        assert reencoded[:15] == wire[:15]
    else:
        assert reencoded == wire
