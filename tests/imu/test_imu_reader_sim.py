"""The real ImuReader against SimImu over a real pty: tracking, staleness, faults, mounting.

The contract test at the end runs against real hardware when ``GAITD_TEST_IMU`` names a
port (with ``GAITD_TEST_IMU_PROTOCOL`` and ``GAITD_TEST_IMU_BAUD``), else against SimImu.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator
from functools import partial
from typing import TYPE_CHECKING

import pytest

from drivers.imu import ImuReader
from drivers.imu import bno08x_rvc as rvc
from drivers.imu import witmotion as wit
from sim_stub.imu import SimImu

if TYPE_CHECKING:
    from tests.imu.conftest import Until

RATES = {"witmotion": 200.0, "bno08x-rvc": 100.0}
LSB = {"witmotion": wit.ANGLE_LSB, "bno08x-rvc": rvc.ANGLE_LSB}


class Body:
    """A stand-in plant: the test sets the attitude, the sim's thread reads it."""

    def __init__(self) -> None:
        self.attitude = (0.0, 0.0, 0.0)

    def __call__(self) -> tuple[float, float, float]:
        return self.attitude


def _polled(reader: ImuReader, predicate: Callable[[], bool]) -> Callable[[], bool]:
    """``predicate`` after a poll stamped with the current time."""

    def check() -> bool:
        reader.poll(time.monotonic())
        return predicate()

    return check


def _shows(reader: ImuReader, target: tuple[float, float, float], tol: float) -> bool:
    a = reader.attitude
    return a is not None and all(
        abs(math.remainder(x - y, math.tau)) <= tol
        for x, y in zip((a.roll, a.pitch, a.yaw), target, strict=True)
    )


@pytest.mark.parametrize("protocol", ["witmotion", "bno08x-rvc"])
def test_reader_tracks_the_plant_attitude(protocol: str, until: Until) -> None:
    body = Body()
    with (
        SimImu(protocol, RATES[protocol], body) as sim,
        ImuReader(sim.port, protocol=protocol) as reader,
    ):
        for target in [(0.1, -0.2, 0.3), (-0.4, 0.35, -2.9), (0.0, 0.0, math.pi)]:
            body.attitude = target
            shown = partial(_shows, reader, target, LSB[protocol])
            assert until(_polled(reader, shown))
            assert not reader.is_stale(time.monotonic())
        counters = reader.counters
        assert counters.checksum_errors == 0 and counters.io_errors == 0
        assert counters.frames >= 3  # at least one per target


@pytest.mark.parametrize("protocol", ["witmotion", "bno08x-rvc"])
def test_stale_after_the_sensor_goes_quiet_and_fresh_again_on_resume(
    protocol: str, until: Until
) -> None:
    with (
        SimImu(protocol, RATES[protocol], Body()) as sim,
        ImuReader(sim.port, protocol=protocol, stale_after=0.1) as reader,
    ):
        assert until(_polled(reader, lambda: not reader.is_stale(time.monotonic())))
        sim.go_quiet()
        assert until(_polled(reader, lambda: reader.is_stale(time.monotonic())))
        frames = reader.counters.frames
        time.sleep(0.05)
        reader.poll(time.monotonic())
        assert reader.counters.frames == frames  # quiet means quiet
        assert reader.is_stale(time.monotonic())
        sim.resume()
        assert until(_polled(reader, lambda: not reader.is_stale(time.monotonic())))
        assert reader.counters.frames > frames


def test_checksum_errors_and_garbage_are_counted_while_tracking_continues(
    until: Until,
) -> None:
    body = Body()
    with SimImu("witmotion", 100.0, body) as sim, ImuReader(sim.port) as reader:
        assert until(_polled(reader, lambda: reader.attitude is not None))
        sim.corrupt_checksums(3)
        sim.inject_garbage(b"\x55\x53\x00garbage\xff" * 3)
        assert until(_polled(reader, lambda: reader.counters.checksum_errors >= 3))
        assert until(_polled(reader, lambda: reader.counters.resyncs >= 1))
        body.attitude = (0.2, 0.1, -0.1)
        assert until(_polled(reader, lambda: _shows(reader, (0.2, 0.1, -0.1), wit.ANGLE_LSB)))
        assert reader.counters.io_errors == 0


def test_a_sensor_mounted_turned_and_flipped_still_gives_the_body_attitude(
    until: Until,
) -> None:
    mounting = (math.pi, 0.0, math.pi / 2)  # upside down and turned 90° to the left
    body = Body()
    body.attitude = (0.15, -0.25, 0.6)
    with (
        SimImu("bno08x-rvc", 100.0, body, mounting=mounting) as sim,
        ImuReader(sim.port, protocol="bno08x-rvc", mounting=mounting) as reader,
    ):
        assert until(_polled(reader, lambda: _shows(reader, body.attitude, 3 * rvc.ANGLE_LSB)))


def test_reader_without_the_mounting_sees_the_sensor_attitude(until: Until) -> None:
    body = Body()
    body.attitude = (0.0, 0.3, 0.0)
    with (
        SimImu("witmotion", 100.0, body, mounting=(0.0, 0.0, math.pi / 2)) as sim,
        ImuReader(sim.port) as reader,
    ):
        # The board's own view of a nose-down body: roll 0.3 at yaw 90°.
        target = (0.3, 0.0, math.pi / 2)
        assert until(_polled(reader, lambda: _shows(reader, target, 3 * wit.ANGLE_LSB)))


def test_simulator_closing_under_the_reader_is_a_fault_status(until: Until) -> None:
    sim = SimImu("bno08x-rvc", 100.0, Body())
    sim.start()
    try:
        with ImuReader(sim.port, protocol="bno08x-rvc", stale_after=0.05) as reader:
            assert until(_polled(reader, lambda: reader.attitude is not None))
            sim.close()
            assert until(_polled(reader, lambda: reader.counters.io_errors > 0))
            assert reader.fault is not None
            assert until(lambda: reader.is_stale(time.monotonic()))
    finally:
        sim.close()


@pytest.fixture
def imu_under_test() -> Iterator[tuple[str, str, int]]:
    """(port, protocol, baud): real hardware from the environment, else a SimImu."""
    port = os.environ.get("GAITD_TEST_IMU")
    protocol = os.environ.get("GAITD_TEST_IMU_PROTOCOL", "witmotion")
    baud = int(os.environ.get("GAITD_TEST_IMU_BAUD", "115200"))
    if port:
        yield port, protocol, baud
        return
    with SimImu(protocol, RATES[protocol], Body(), baud=baud) as sim:
        yield sim.port, protocol, baud


def test_contract_fresh_attitude_within_a_second(
    imu_under_test: tuple[str, str, int], until: Until
) -> None:
    port, protocol, baud = imu_under_test
    with ImuReader(port, protocol=protocol, baud=baud) as reader:
        assert until(_polled(reader, lambda: not reader.is_stale(time.monotonic())))
        attitude = reader.attitude
        assert attitude is not None
        assert abs(attitude.roll) <= math.pi and abs(attitude.pitch) <= math.pi / 2
        assert reader.counters.io_errors == 0
        assert reader.fault is None
