"""The episodes' IMU: the controller sees the trunk's attitude as late as the robot's
sensor delivers it (calibration/sensing.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calibration.episode import layout_of, twin_of
from calibration.sensing import SHIPPED_IMU, ImuTiming, SampledAttitude, SensedTwins
from controllers.gaits import gaits_for
from controllers.locomotion import GaitCommand, Locomotion
from sim_stub.twin.batch import TwinBatch


def test_the_shipped_quadrupeds_imu_is_a_bno08x_at_100_hz_on_115200_baud() -> None:
    timing = SHIPPED_IMU["quadruped"]
    assert timing.rate_hz == 100.0
    assert timing.transfer == pytest.approx(19 * 10 / 115200)  # 1.65 ms


@pytest.mark.parametrize(("make", "match"), [
    (lambda: ImuTiming.of("mpu6050", 115200, 100.0), "unknown IMU protocol 'mpu6050'"),
    (lambda: ImuTiming(0.0, 0.001), "positive number of Hz"),
    (lambda: ImuTiming(100.0, float("nan")), "transfer time"),
])
def test_impossible_timings_are_refused(make: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()  # type: ignore[operator]


@settings(max_examples=60, deadline=None)
@given(rate=st.sampled_from([20.0, 50.0, 100.0, 125.0, 200.0]),
       transfer=st.floats(0.0, 0.006), tick=st.sampled_from([0.002, 0.004, 0.02]))
def test_a_tick_sees_the_newest_sample_that_has_arrived(rate: float, transfer: float,
                                                        tick: float) -> None:
    # Offered every 2 ms physics step, the attitude is the time itself, so what a tick
    # sees says when it was sampled: at least the line's transfer time ago, and at most
    # a sample period (and the step the instant fell in) before that.
    imu, step, period = SampledAttitude(ImuTiming(rate, transfer)), 0.002, 1.0 / rate
    per_tick = round(tick / step)
    ages = []
    for k in range(300):
        t = k * step
        imu.offer(t, np.array([t, 0.0, 0.0]))
        if k % per_tick == 0 and t >= transfer:
            ages.append(t - float(imu.seen(t)[0]))
    assert min(ages) >= transfer - 1e-9
    assert max(ages) < period + step + transfer + 1e-9


def test_sensed_twins_hand_the_controller_the_sample_that_arrived_before_the_tick() -> None:
    # A 125 Hz IMU on a 250 Hz loop, 1 ms on the line: a sample every other tick, seen
    # from the tick after it was taken.
    layout = layout_of("quadruped")
    sims = TwinBatch(twin_of("quadruped", layout), 2)
    loco = Locomotion(layout, gaits_for(layout), batch=2, gait="walk-rg")
    loop = SensedTwins(sims, ImuTiming(125.0, 0.001), 250.0)
    sims.reset(loco.stand_pose())
    loop.start()
    truth = [sims.attitude.copy()]  # at the end of each tick, from t = 0
    for k in range(40):
        seen = loop.attitude_seen
        newest = max(m for m in range(0, k + 1, 2) if 4 * m + 1 <= 4 * k or m == 0)
        np.testing.assert_array_equal(seen, truth[newest])
        out = loco.step(0.004, GaitCommand("walk-rg"), seen)
        loop.tick(out.position, out.velocity)
        truth.append(sims.attitude.copy())
    assert not np.array_equal(truth[-1], truth[-2])  # the body did move
