"""SimImu on its own: configuration it refuses, bytes it emits, faults it injects."""

from __future__ import annotations

import itertools
import math
import threading
import time
from pathlib import Path

import pytest
import serial

from drivers.imu import bno08x_rvc as rvc
from drivers.imu import witmotion as wit
from sim_stub.imu import SimImu

G = 9.80665


def _level() -> tuple[float, float, float]:
    return (0.0, 0.0, 0.0)


def _collect(sim: SimImu, seconds: float) -> bytes:
    """Raw bytes from the sim's pty for ``seconds`` (a plain pyserial reader)."""
    data = b""
    with serial.Serial(sim.port, 115200, timeout=0) as port:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            data += port.read(4096)
            time.sleep(0.005)
    return data


@pytest.mark.parametrize(
    ("protocol", "rate", "kwargs", "message"),
    [
        ("nmea", 10.0, {}, "unknown IMU protocol"),
        ("witmotion", 150.0, {}, "outputs at"),
        ("bno08x-rvc", 200.0, {}, "outputs at 100 Hz"),
        ("witmotion", 10.0, {"baud": 1234}, "1234 baud"),
        ("bno08x-rvc", 100.0, {"baud": 9600}, "supported: 115200"),
        ("witmotion", 200.0, {"baud": 9600}, "more than 9600 baud"),
        ("witmotion", 10.0, {"mounting": (1.0,)}, "mounting"),
    ],
)
def test_configurations_a_real_sensor_cannot_have_are_refused(
    protocol: str, rate: float, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        SimImu(protocol, rate, _level, **kwargs)  # type: ignore[arg-type]


def test_source_must_be_callable() -> None:
    with pytest.raises(ValueError, match="callable"):
        SimImu("witmotion", 10.0, (0.0, 0.0, 0.0))  # type: ignore[arg-type]


def test_witmotion_sample_is_the_factory_default_content() -> None:
    with SimImu("witmotion", 50.0, lambda: (0.0, 0.3, 0.0)) as sim:
        data = _collect(sim, 0.3)
    kinds = [data[k + 1] for k in range(0, len(data) - 1, wit.FRAME_LENGTH)]
    assert len(data) % 44 == 0 and len(data) >= 44
    assert kinds[:4] == [0x51, 0x52, 0x53, 0x54]
    frames, rest, stats = wit.parse(data)
    assert rest == b"" and stats.checksum_errors == 0
    assert stats.ignored == len(data) // 44  # one magnetic frame per sample
    accel = next(f for f in frames if isinstance(f, wit.Acceleration))
    # Nose down by 0.3: gravity's specific force leans back along the sensor's x axis.
    assert (accel.x, accel.y, accel.z) == pytest.approx(
        (-G * math.sin(0.3), 0.0, G * math.cos(0.3)), abs=2 * wit.ACCEL_LSB
    )


def test_rvc_index_counts_up_one_per_frame() -> None:
    with SimImu("bno08x-rvc", 100.0, _level) as sim:
        data = _collect(sim, 0.3)
    frames, _, stats = rvc.parse(data)
    assert len(frames) >= 5 and stats.checksum_errors == 0
    counters = [f.counter for f in frames]
    assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(counters))
    assert frames[0].z == pytest.approx(G, abs=rvc.ACCEL_LSB)


def test_rate_is_held_on_a_loaded_machine() -> None:
    with SimImu("witmotion", 100.0, _level) as sim:
        time.sleep(1.0)
        samples = sim.samples
    assert 50 <= samples <= 103  # generous: the machine is shared


def test_gyro_frames_carry_the_rotation_rate() -> None:
    start = time.monotonic()
    with SimImu("witmotion", 100.0, lambda: (0.0, 0.0, 0.8 * (time.monotonic() - start))) as sim:
        data = _collect(sim, 0.4)
    rates = [f.z for f in wit.parse(data)[0] if isinstance(f, wit.AngularVelocity)][1:]
    assert rates
    assert sum(rates) / len(rates) == pytest.approx(0.8, rel=0.1)


def test_upside_down_mounting_flips_gravity() -> None:
    with SimImu("bno08x-rvc", 100.0, _level, mounting=(math.pi, 0.0, 0.0)) as sim:
        data = _collect(sim, 0.2)
    frame = rvc.parse(data)[0][0]
    assert frame.z == pytest.approx(-G, abs=rvc.ACCEL_LSB)
    assert abs(frame.roll) == pytest.approx(math.pi, abs=rvc.ANGLE_LSB)


def test_injected_faults_reach_the_wire() -> None:
    def read_for(port: serial.Serial, seconds: float) -> bytes:
        data = b""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            data += port.read(4096)
            time.sleep(0.005)
        return data

    with SimImu("bno08x-rvc", 100.0, _level) as sim, serial.Serial(sim.port, timeout=0) as port:
        sim.corrupt_checksums(2)
        sim.inject_garbage(b"\x01\x02\x03")
        data = read_for(port, 0.2)
        sim.go_quiet()
        time.sleep(0.05)  # a sample already past the quiet check still lands
        port.read(4096)
        quiet_from = sim.samples
        silent = read_for(port, 0.2)
        assert sim.samples == quiet_from
        sim.resume()
        again = read_for(port, 0.2)
    assert b"\x01\x02\x03" in data
    _, _, stats = rvc.parse(data)
    assert stats.checksum_errors >= 2
    assert silent == b""
    assert len(rvc.parse(again)[0]) >= 3


@pytest.mark.parametrize(("call", "arg"), [("corrupt_checksums", -1), ("inject_garbage", "x")])
def test_bad_fault_arguments_are_refused(call: str, arg: object) -> None:
    sim = SimImu("witmotion", 10.0, _level)
    try:
        with pytest.raises(ValueError):
            getattr(sim, call)(arg)
    finally:
        sim.close()


def test_overrun_drops_bytes_when_nobody_reads() -> None:
    with SimImu("witmotion", 10.0, _level) as sim:
        sim.inject_garbage(bytes(200_000))  # far beyond what a pty buffers
        deadline = time.monotonic() + 5.0
        while sim.dropped_bytes == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.dropped_bytes > 0


def test_source_failure_stops_output_and_surfaces_at_close() -> None:
    calls = threading.Event()

    def broken() -> tuple[float, float, float]:
        calls.set()
        raise ZeroDivisionError("plant diverged")

    sim = SimImu("witmotion", 10.0, broken)
    sim.start()
    assert calls.wait(5.0)
    with pytest.raises(RuntimeError, match="plant diverged") as info:
        sim.close()
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_lifecycle_start_once_close_releases_the_pty() -> None:
    sim = SimImu("witmotion", 10.0, _level)
    path = sim.port
    assert Path(path).exists()
    sim.start()
    with pytest.raises(RuntimeError, match="once"):
        sim.start()
    sim.close()
    sim.close()
    with pytest.raises(RuntimeError):
        sim.start()
