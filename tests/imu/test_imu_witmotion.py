"""WitMotion codec: exact bytes from the datasheet formulas, scaling, signs, resync."""

from __future__ import annotations

import math

import pytest

from drivers.imu import witmotion as wit
from drivers.imu.protocol import ParseStats

G = 9.80665

# Worked by hand from WT901 datasheet §5.1.2–5.1.4: little-endian words, checksum = low
# byte of the sum of the first ten bytes.
# Angle: roll +90° = 16384 = 00 40; pitch −45° = −8192 = 00 E0; yaw 180° = −32768 = 00 80.
ANGLE_BYTES = bytes.fromhex("55 53 00 40 00 E0 00 80 00 00 48")
# Acceleration: ax −0.5 g = −1024 = 00 FC; ay 0; az +1 g = 2048 = 00 08; 25.00 °C = C4 09.
ACCEL_BYTES = bytes.fromhex("55 51 00 FC 00 00 00 08 C4 09 77")
# Angular velocity: wx −1 count = FF FF; wy 0; wz +250 °/s = 4096 = 00 10; T 0.
GYRO_BYTES = bytes.fromhex("55 52 FF FF 00 00 00 10 00 00 B5")


def test_datasheet_frames_decode_with_units_and_signs() -> None:
    frames, rest, stats = wit.parse(ANGLE_BYTES + ACCEL_BYTES + GYRO_BYTES)
    assert rest == b""
    assert stats == ParseStats(0, 0, 0)
    angle, accel, gyro = frames
    assert isinstance(angle, wit.Angle)
    assert angle.roll == pytest.approx(math.pi / 2)
    assert angle.pitch == pytest.approx(-math.pi / 4)
    assert angle.yaw == pytest.approx(-math.pi)  # ±180° share the code 0x8000
    assert isinstance(accel, wit.Acceleration)
    assert (accel.x, accel.y, accel.z) == pytest.approx((-0.5 * G, 0.0, G))
    assert accel.temperature == pytest.approx(25.0)
    assert isinstance(gyro, wit.AngularVelocity)
    assert gyro.x == pytest.approx(-math.radians(2000.0) / 32768)
    assert gyro.z == pytest.approx(math.radians(250.0))


def test_encode_reproduces_the_datasheet_bytes() -> None:
    assert wit.encode(wit.Angle(math.pi / 2, -math.pi / 4, math.pi, 0)) == ANGLE_BYTES
    assert wit.encode(wit.Acceleration(-0.5 * G, 0.0, G, 25.0)) == ACCEL_BYTES
    assert wit.encode(wit.AngularVelocity(-wit.GYRO_LSB, 0.0, math.radians(250.0), 0.0)) == (
        GYRO_BYTES
    )


def test_full_scale_edges() -> None:
    top = wit.frame(wit.ACCELERATION, (32767, -32768, 0, 0))
    (accel,), _, _ = wit.parse(top)
    assert isinstance(accel, wit.Acceleration)
    assert accel.x == pytest.approx(16 * G * 32767 / 32768)
    assert accel.y == pytest.approx(-16 * G)
    with pytest.raises(ValueError, match="outside the WitMotion range"):
        wit.encode(wit.Acceleration(16.5 * G, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="outside the WitMotion range"):
        wit.encode(wit.AngularVelocity(0.0, math.radians(2001.0), 0.0, 0.0))


def test_angles_wrap_instead_of_overflowing() -> None:
    for angle in (math.pi, -math.pi, 3 * math.pi):
        (decoded,), _, _ = wit.parse(wit.encode(wit.Angle(0.0, 0.0, angle, 0)))
        assert isinstance(decoded, wit.Angle)
        assert math.remainder(decoded.yaw - angle, math.tau) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: wit.frame(0x60, (0, 0, 0, 0)), "not in 0x50..0x5A"),
        (lambda: wit.frame(wit.ANGLE, (0, 0, 0, 40000)), "four int16 words"),
        (lambda: wit.frame(wit.ANGLE, (0, 0, 0)), "four int16 words"),  # type: ignore[arg-type]
        (lambda: wit.encode(wit.Angle(math.nan, 0.0, 0.0, 0)), "not finite"),
        (lambda: wit.encode(wit.Acceleration(math.inf, 0.0, 0.0, 0.0)), "outside"),
    ],
)
def test_bad_values_are_refused_clearly(call: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()  # type: ignore[operator]


def test_other_types_are_consumed_and_counted_not_returned() -> None:
    magnetic = wit.frame(wit.MAGNETIC, (100, -200, 300, 2500))
    port_status = wit.frame(0x55, (1, 0, 0, 0))  # type 0x55 after header 0x55
    frames, rest, stats = wit.parse(magnetic + port_status + ANGLE_BYTES)
    assert [type(f) for f in frames] == [wit.Angle]
    assert stats == ParseStats(checksum_errors=0, resyncs=0, ignored=2)
    assert rest == b""


def test_bad_checksum_is_counted_and_the_next_frame_recovered() -> None:
    broken = ACCEL_BYTES[:-1] + bytes((ACCEL_BYTES[-1] ^ 0x01,))
    frames, rest, stats = wit.parse(broken + ANGLE_BYTES)
    assert [type(f) for f in frames] == [wit.Angle]
    assert stats.checksum_errors == 1
    assert stats.resyncs == 1
    assert rest == b""


def test_frame_starting_inside_a_truncated_one_is_found() -> None:
    frames, _, stats = wit.parse(ACCEL_BYTES[:6] + ANGLE_BYTES)
    assert [type(f) for f in frames] == [wit.Angle]
    assert stats.resyncs == 1


def test_partial_frame_is_kept_as_rest_and_completed_later() -> None:
    for cut in range(1, wit.FRAME_LENGTH):
        frames, rest, _ = wit.parse(b"\x00\x01" + ANGLE_BYTES[:cut])
        assert frames == []
        assert rest == ANGLE_BYTES[:cut]
        frames, rest, _ = wit.parse(rest + ANGLE_BYTES[cut:])
        assert [type(f) for f in frames] == [wit.Angle]
        assert rest == b""


def test_header_with_unknown_type_is_skipped_not_kept() -> None:
    frames, rest, stats = wit.parse(b"\x55\x20" + ANGLE_BYTES + b"\x55\x99\x00")
    assert [type(f) for f in frames] == [wit.Angle]
    assert rest == b""
    assert stats.checksum_errors == 0
    assert stats.resyncs == 2


def test_attitude_only_from_angle_frames() -> None:
    frames, _, _ = wit.parse(ACCEL_BYTES + ANGLE_BYTES)
    assert wit.attitude(frames[0]) is None
    assert wit.attitude(frames[1]) == pytest.approx((math.pi / 2, -math.pi / 4, -math.pi))
