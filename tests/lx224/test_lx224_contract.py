"""One contract test, two targets (STYLE §5): the simulator, or real servos on the bench.

Set ``GAITD_TEST_HW=/dev/ttyUSB0`` (and ``GAITD_TEST_HW_IDS=1-18``, default ``1``) to run it
against hardware. It is safe on a robot: it reads every position, then commands each servo
to where it already is (which loads it), and checks the driver's view of the bus.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np
import pytest

from drivers.lx224.bus import LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.lx224.protocol import UNIT_RAD
from sim_stub.lx224_bus import SimServoBus


def _ids(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += range(int(lo), int(hi or lo) + 1)
    return out


@pytest.fixture
def target(make_sim: Callable[..., SimServoBus]) -> tuple[str, list[int]]:
    port = os.environ.get("GAITD_TEST_HW")
    if port:
        return port, _ids(os.environ.get("GAITD_TEST_HW_IDS", "1"))
    sim = make_sim([1, 2, 3], positions=[430, 500, 575])
    return sim.port, [1, 2, 3]


def test_read_then_hold_every_servo(target: tuple[str, list[int]]) -> None:
    port, ids = target
    servos = [ServoJoint(servo_id=i, name=f"servo{i}", lower=-2.0, upper=2.0) for i in ids]
    period = 0.05
    with LX224Bus(port, servos, tick_period=period, reply_timeout=0.02) as bus:
        start = bus.read_all_positions(2.0)
        assert np.isfinite(start).all(), f"no position from {np.array(ids)[~np.isfinite(start)]}"
        deadline = time.monotonic()
        for _ in range(10):
            bus.collect(time.monotonic())
            bus.write(start, time.monotonic())
            deadline += period
            serve_until([bus], deadline)
        assert all(h.responding for h in bus.health), bus.health
        assert bus.stats.checksum_errors == 0 and bus.stats.foreign_frames == 0
        np.testing.assert_allclose(bus.positions, start, atol=3 * UNIT_RAD)
