"""ImuReader over a real pty, with the test writing exact bytes on the device side."""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

import pytest

from drivers.errors import DeviceIOError, DeviceNotAvailableError
from drivers.imu import ImuCounters, ImuReader
from drivers.imu import bno08x_rvc as rvc
from drivers.imu import witmotion as wit

if TYPE_CHECKING:
    from tests.imu.conftest import PtyPair, Until


def _angle(roll: float, pitch: float, yaw: float) -> bytes:
    return wit.encode(wit.Angle(roll, pitch, yaw, 0))


def _rvc(roll: float, pitch: float, yaw: float) -> bytes:
    return rvc.encode(rvc.RvcFrame(0, yaw, pitch, roll, 0.0, 0.0, 9.8))


def _receive(reader: ImuReader, until: Until, total_bytes: int, now: float = 10.0) -> None:
    """Poll (always with time ``now``) until ``total_bytes`` have arrived in all."""

    def arrived() -> bool:
        reader.poll(now)
        return reader.counters.bytes >= total_bytes

    assert until(arrived)


@pytest.mark.parametrize(
    ("protocol", "encode", "lsb"),
    [("witmotion", _angle, wit.ANGLE_LSB), ("bno08x-rvc", _rvc, rvc.ANGLE_LSB)],
)
def test_attitude_in_radians_stamped_with_the_poll_time(
    pty_pair: PtyPair, until: Until, protocol: str, encode: object, lsb: float
) -> None:
    data = encode(0.25, -0.5, 1.5)  # type: ignore[operator]
    with ImuReader(pty_pair.path, protocol=protocol) as reader:
        assert reader.attitude is None
        assert reader.is_stale(0.0)
        pty_pair.send(data)
        _receive(reader, until, len(data), now=42.0)
        attitude = reader.attitude
        assert attitude is not None
        assert (attitude.roll, attitude.pitch, attitude.yaw) == pytest.approx(
            (0.25, -0.5, 1.5), abs=lsb
        )
        assert attitude.timestamp == 42.0
        assert reader.counters == ImuCounters(1, 0, 0, 0, 0, len(data))


def test_staleness_follows_the_latest_attitude(pty_pair: PtyPair, until: Until) -> None:
    with ImuReader(pty_pair.path, protocol="witmotion", stale_after=0.1) as reader:
        pty_pair.send(_angle(0.0, 0.0, 0.0))
        _receive(reader, until, wit.FRAME_LENGTH, now=5.0)
        assert not reader.is_stale(5.0)
        assert not reader.is_stale(5.1)
        assert reader.is_stale(5.1001)
        reader.poll(7.0)  # nothing new arrived: the attitude keeps its age
        assert reader.is_stale(7.0)
        assert reader.is_stale(math.nan)


def test_a_frame_split_across_polls_is_completed(pty_pair: PtyPair, until: Until) -> None:
    frame = _rvc(0.1, 0.2, 0.3)
    with ImuReader(pty_pair.path, protocol="bno08x-rvc") as reader:
        pty_pair.send(frame[:7])
        _receive(reader, until, 7, now=1.0)
        assert reader.attitude is None
        pty_pair.send(frame[7:])
        _receive(reader, until, len(frame), now=2.0)
        assert reader.attitude is not None
        assert reader.attitude.timestamp == 2.0
        assert reader.counters.frames == 1


def test_latest_attitude_of_a_batch_wins_and_other_frames_are_counted(
    pty_pair: PtyPair, until: Until
) -> None:
    data = (
        _angle(0.1, 0.0, 0.0)
        + wit.encode(wit.Acceleration(0.0, 0.0, 9.8, 20.0))
        + _angle(0.2, 0.0, 0.0)
        + wit.frame(wit.MAGNETIC, (1, 2, 3, 4))
    )
    with ImuReader(pty_pair.path) as reader:
        pty_pair.send(data)
        _receive(reader, until, len(data))
        assert reader.attitude is not None
        assert reader.attitude.roll == pytest.approx(0.2, abs=wit.ANGLE_LSB)
        assert reader.counters.frames == 4
        assert reader.counters.ignored == 1


def test_garbage_and_bad_checksums_are_counted_and_survived(
    pty_pair: PtyPair, until: Until
) -> None:
    good = _rvc(0.0, 0.3, 0.0)
    bad = good[:-1] + bytes((good[-1] ^ 0x5A,))
    data = b"\x13\x37" + bad + good
    with ImuReader(pty_pair.path, protocol="bno08x-rvc") as reader:
        pty_pair.send(data)
        _receive(reader, until, len(data))
        counters = reader.counters
        assert (counters.frames, counters.checksum_errors) == (1, 1)
        assert counters.resyncs >= 1
        assert reader.attitude is not None
        assert reader.attitude.pitch == pytest.approx(0.3, abs=rvc.ANGLE_LSB)


def test_mounting_turns_sensor_attitude_into_the_body_attitude(
    pty_pair: PtyPair, until: Until
) -> None:
    frame = _angle(0.3, 0.0, math.pi / 2)  # board yawed 90°, body pitched 0.3 nose down
    with ImuReader(pty_pair.path, mounting=(0.0, 0.0, math.pi / 2)) as reader:
        pty_pair.send(frame)
        _receive(reader, until, len(frame))
        assert reader.attitude is not None
        body = (reader.attitude.roll, reader.attitude.pitch, reader.attitude.yaw)
        assert body == pytest.approx((0.0, 0.3, 0.0), abs=2 * wit.ANGLE_LSB)


def test_bytes_buffered_before_open_are_discarded(pty_pair: PtyPair, until: Until) -> None:
    pty_pair.send(_angle(0.5, 0.0, 0.0))
    with ImuReader(pty_pair.path) as reader:
        fresh = _angle(-0.5, 0.0, 0.0)
        pty_pair.send(fresh)
        _receive(reader, until, len(fresh))
        assert reader.counters.bytes == len(fresh)
        assert reader.attitude is not None
        assert reader.attitude.roll == pytest.approx(-0.5, abs=wit.ANGLE_LSB)


def test_device_gone_is_a_status_not_an_exception(pty_pair: PtyPair, until: Until) -> None:
    with ImuReader(pty_pair.path) as reader:
        pty_pair.send(_angle(0.0, 0.0, 0.0))
        _receive(reader, until, wit.FRAME_LENGTH, now=1.0)
        os.close(pty_pair.master)  # the USB adapter is pulled
        pty_pair.master = -1
        reader.poll(1.05)
        reader.poll(1.2)
        assert reader.counters.io_errors == 2
        # worded like a joint bus's fault, so the service shows it as "imu: port ...: ..."
        assert reader.fault is not None and reader.fault.startswith(f"port {pty_pair.path}: ")
        assert reader.is_stale(1.2)
        assert reader.attitude is not None and reader.attitude.timestamp == 1.0


def test_poll_after_close_raises_and_close_twice_is_fine(pty_pair: PtyPair) -> None:
    reader = ImuReader(pty_pair.path)
    reader.close()
    reader.close()
    with pytest.raises(DeviceIOError, match="closed"):
        reader.poll(0.0)


def test_non_finite_poll_time_is_refused_and_changes_nothing(
    pty_pair: PtyPair, until: Until
) -> None:
    with ImuReader(pty_pair.path) as reader:
        pty_pair.send(_angle(0.1, 0.0, 0.0))
        _receive(reader, until, wit.FRAME_LENGTH, now=3.0)
        before = (reader.attitude, reader.counters)
        pty_pair.send(_angle(0.2, 0.0, 0.0))
        with pytest.raises(ValueError, match="finite"):
            reader.poll(math.inf)
        assert (reader.attitude, reader.counters) == before


def test_port_that_does_not_exist_is_not_available() -> None:
    with pytest.raises(DeviceNotAvailableError, match="/dev/pts/no-such-imu"):
        ImuReader("/dev/pts/no-such-imu")
    with pytest.raises(DeviceNotAvailableError, match="nope://"):
        ImuReader("nope://imu")


def test_second_reader_on_the_same_port_is_refused(pty_pair: PtyPair, until: Until) -> None:
    with ImuReader(pty_pair.path) as first:
        with pytest.raises(DeviceNotAvailableError):
            ImuReader(pty_pair.path)
        pty_pair.send(_angle(0.1, 0.0, 0.0))
        _receive(first, until, wit.FRAME_LENGTH)
        assert first.attitude is not None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"protocol": "nmea"}, "unknown IMU protocol 'nmea'"),
        ({"protocol": ["witmotion"]}, "unknown IMU protocol"),
        ({"protocol": "witmotion", "baud": 12345}, "12345 baud"),
        ({"protocol": "bno08x-rvc", "baud": 9600}, "supported: 115200"),
        ({"baud": True}, "baud"),
        ({"mounting": (0.0, 0.0)}, "mounting"),
        ({"mounting": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "reflection"),
        ({"stale_after": 0.0}, "stale_after"),
        ({"stale_after": -1.0}, "stale_after"),
        ({"stale_after": math.inf}, "stale_after"),
        ({"stale_after": math.nan}, "stale_after"),
        ({"stale_after": "0.1"}, "stale_after"),
        ({"stale_after": True}, "stale_after"),
    ],
)
def test_bad_configuration_is_refused_before_opening_anything(
    pty_pair: PtyPair, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        ImuReader(pty_pair.path, **kwargs)  # type: ignore[arg-type]
    # Nothing was left open or locked: a correct reader opens the same port.
    ImuReader(pty_pair.path).close()


@pytest.mark.parametrize("port", ["", None, 7])
def test_port_must_be_a_path_or_url(port: object) -> None:
    with pytest.raises(ValueError, match="device path or URL"):
        ImuReader(port)  # type: ignore[arg-type]
