"""BNO08x UART-RVC codec: the datasheet's worked example, scaling, signs, resync."""

from __future__ import annotations

import math

import pytest

from drivers.imu import bno08x_rvc as rvc
from drivers.imu.protocol import ParseStats

# BNO080 datasheet 1000-3927 §1.3.5.2: index 222, yaw 0.01°, pitch −1.10°, roll 20.85°,
# acceleration x −371 mg, y −20 mg, z 977 mg, reserved 0 0 0, checksum E7.
EXAMPLE = bytes.fromhex("AA AA DE 01 00 92 FF 25 08 8D FE EC FF D1 03 00 00 00 E7")
MG = 9.80665e-3


def test_datasheet_example_decodes_with_units_and_signs() -> None:
    frames, rest, stats = rvc.parse(EXAMPLE)
    assert rest == b""
    assert stats == ParseStats(0, 0, 0)
    (frame,) = frames
    assert frame.counter == 222
    assert math.degrees(frame.yaw) == pytest.approx(0.01)
    assert math.degrees(frame.pitch) == pytest.approx(-1.10)
    assert math.degrees(frame.roll) == pytest.approx(20.85)
    assert (frame.x, frame.y, frame.z) == pytest.approx((-371 * MG, -20 * MG, 977 * MG))
    assert rvc.attitude(frame) == (frame.roll, frame.pitch, frame.yaw)


def test_encode_reproduces_the_datasheet_example() -> None:
    frame = rvc.RvcFrame(
        222,
        math.radians(0.01),
        math.radians(-1.10),
        math.radians(20.85),
        -371 * MG,
        -20 * MG,
        977 * MG,
    )
    assert rvc.encode(frame) == EXAMPLE


def test_reserved_bytes_are_read_but_not_interpreted() -> None:
    body = bytearray(EXAMPLE[2:18])
    body[13:16] = b"\x03\x01\x00"  # later firmware: motion intent, motion request
    frame = rvc.HEADER + bytes(body) + bytes((rvc.checksum(bytes(body)),))
    (decoded,), _, _ = rvc.parse(frame)
    (example,), _, _ = rvc.parse(EXAMPLE)
    assert decoded == example


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (rvc.RvcFrame(256, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "index"),
        (rvc.RvcFrame(0, 0.0, math.radians(90.5), 0.0, 0.0, 0.0, 0.0), "pitch"),
        (rvc.RvcFrame(0, math.radians(181.0), 0.0, 0.0, 0.0, 0.0, 0.0), "yaw"),
        (rvc.RvcFrame(0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0), "roll"),
        (rvc.RvcFrame(0, 0.0, 0.0, 0.0, 0.0, 0.0, 40.0 * 9.81), "acceleration z"),
    ],
)
def test_out_of_range_values_are_refused_clearly(frame: rvc.RvcFrame, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        rvc.encode(frame)


def test_bad_checksum_is_counted_and_the_next_frame_recovered() -> None:
    broken = EXAMPLE[:-1] + b"\xe8"
    frames, rest, stats = rvc.parse(broken + EXAMPLE)
    assert len(frames) == 1
    assert stats.checksum_errors == 1
    assert rest == b""


def test_stray_header_byte_before_a_frame() -> None:
    frames, rest, stats = rvc.parse(b"\x10\xaa" + EXAMPLE)
    assert len(frames) == 1
    assert rest == b""
    # "AA AA AA": the first pair is a false header that fails its checksum.
    assert stats.checksum_errors == 1


def test_index_byte_equal_to_the_header_is_fine() -> None:
    frame = rvc.encode(rvc.RvcFrame(0xAA, 0.1, 0.2, 0.3, 0.0, 0.0, 9.8))
    frames, _, stats = rvc.parse(frame + frame)
    assert [f.counter for f in frames] == [0xAA, 0xAA]
    assert stats.checksum_errors == 0


def test_partial_frame_is_kept_as_rest_and_completed_later() -> None:
    for cut in range(1, rvc.FRAME_LENGTH):
        frames, rest, _ = rvc.parse(b"\x00" + EXAMPLE[:cut])
        assert frames == []
        assert rest == EXAMPLE[:cut]
        frames, rest, _ = rvc.parse(rest + EXAMPLE[cut:])
        assert len(frames) == 1
        assert rest == b""


def test_garbage_without_header_is_dropped() -> None:
    frames, rest, stats = rvc.parse(b"\x01\x02\x03")
    assert (frames, rest, stats.resyncs) == ([], b"", 1)
