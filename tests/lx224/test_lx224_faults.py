"""Every injected fault is detected and reported while the other servos keep being driven."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pytest
from test_lx224_bus import joints_for, make_bus, run_ticks, targets_at

from drivers.lx224.bus import LX224Bus, serve_until
from drivers.lx224.health import ServoHealth
from sim_stub.lx224_bus import SimServoBus
from sim_stub.lx224_faults import Absent, BadChecksum, DelayReplies, DropReplies, Fault, Silent
from sim_stub.lx224_servo import SimServo

__all__ = ["make_bus"]  # the fixture, re-exported for pytest

MakeSim = Callable[..., SimServoBus]
PERIOD = 0.02
TIMEOUT = 0.01  # short enough that two misses fit in a tick, long enough for this machine
IDS = range(1, 7)
FAULTY = 3


def _tick_until(bus: LX224Bus, done: Callable[[], bool], first: int, limit: int = 50) -> int:
    """Run ticks from ``first`` until ``done()``; the tick index reached."""
    k = first
    while not done():
        assert k < first + limit, f"not reached in {limit} ticks: {bus.health}"
        run_ticks([bus], 1, PERIOD, first=k)
        k += 1
    return k


def _settled(servo: SimServo) -> float:
    """The servo's position once it has stopped moving (speed limit: ≤ 0.4 s here)."""
    before = servo.position_units
    for _ in range(40):
        time.sleep(PERIOD)
        now = servo.position_units
        if now == before:
            return now
        before = now
    raise AssertionError("servo never settled")


def _faulty(bus: LX224Bus) -> ServoHealth:
    return bus.health[FAULTY - 1]


def _others(bus: LX224Bus) -> list[ServoHealth]:
    return [h for h in bus.health if h.servo_id != FAULTY]


@pytest.mark.parametrize(
    "fault",
    [
        Absent(FAULTY),
        Silent(FAULTY),
        DropReplies(FAULTY, 1.0),
        DelayReplies(FAULTY, 2 * TIMEOUT),
        BadChecksum(FAULTY, 1.0),
    ],
    ids=lambda f: type(f).__name__,
)
def test_servo_that_stops_answering_is_reported_within_a_few_ticks(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus], fault: Fault
) -> None:
    sim = make_sim(IDS)
    bus = make_bus(sim.port, joints_for(IDS), tick_period=PERIOD, echo=False, reply_timeout=TIMEOUT)
    # Every servo answering, and none with a miss in a row behind it: on a loaded host a
    # pty's transfer can outlast the timeout, and such a miss is not the fault's.
    first = _tick_until(
        bus, lambda: all(h.responding and h.consecutive_missed == 0 for h in bus.health), 0
    )
    missed_before = _faulty(bus).replies_missed
    sim.inject(fault)
    held = _settled(sim.servo(FAULTY))  # the last move it heard completes
    ticks = _tick_until(bus, lambda: not _faulty(bus).responding, first) - first
    # Reported on the second miss in a row: its turn, then the immediate retry.
    assert _faulty(bus).replies_missed - missed_before == 2, _faulty(bus)
    assert ticks <= 10  # a few ticks; generous because this machine is shared
    run_ticks([bus], 5, PERIOD, first=first + ticks)
    # A delayed reply is read (and counted late) when it lands on a quiet wire. Ticks that
    # a loaded host runs back to back send into it: the reply is garbled and so is what the
    # others hear of that batch. Tick on, with a quiet wire after each tick, until a batch
    # went out clean (and, for a delayed servo, a late reply has landed).
    k = first + ticks + 5
    while True:
        collisions = sim.collisions
        last = run_ticks([bus], 1, PERIOD, first=k)[0]
        serve_until([bus], time.monotonic() + 3 * TIMEOUT)
        k += 1
        clean = sim.collisions == collisions
        if clean and (_faulty(bus).late_replies or not isinstance(fault, DelayReplies)):
            break
        assert k < first + 60, f"no clean batch in 50 ticks: {sim.collisions} collisions"
    assert all(h.responding for h in _others(bus)), bus.health
    # Each move takes its move time, and on a loaded host the last batch may reach the
    # servos late: compare where they come to rest, not where they are on the way.
    reached = np.array([_settled(s) for s in sim.servos])
    others = [i for i in range(6) if i != FAULTY - 1]
    expected = np.array(bus._map.to_units(last))
    assert np.abs(reached[others] - expected[others]).max() <= 1.0, "others keep being driven"
    health = _faulty(bus)
    assert health.replies_missed >= 2
    if isinstance(fault, DelayReplies):
        assert health.late_replies >= 1, (sim.collisions, health)
    if isinstance(fault, BadChecksum):
        assert health.checksum_errors >= 2
    if isinstance(fault, Absent):
        assert sim.servo(FAULTY).position_units == held, "an absent servo hears nothing"
    else:
        assert sim.servo(FAULTY).position_units == pytest.approx(expected[FAULTY - 1], abs=1)


def test_dropped_replies_are_counted_and_a_recovered_servo_responds_again(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(IDS, seed=3)
    bus = make_bus(sim.port, joints_for(IDS), tick_period=PERIOD, echo=False, reply_timeout=TIMEOUT)
    run_ticks([bus], 3, PERIOD)
    sim.inject(DropReplies(FAULTY, 0.5))
    run_ticks([bus], 15, PERIOD, first=3)
    assert _faulty(bus).replies_missed >= 2
    sim.inject(Silent(FAULTY))
    run_ticks([bus], 10, PERIOD, first=18)
    assert not _faulty(bus).responding
    sim.clear_faults()
    run_ticks([bus], 10, PERIOD, first=28)
    assert _faulty(bus).responding, "a servo that answers again is reported again"


def test_over_temperature_and_supply_out_of_range_are_flagged(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(IDS)
    bus = make_bus(
        sim.port,
        joints_for(IDS),
        tick_period=PERIOD,
        echo=False,
        reply_timeout=TIMEOUT,
        telemetry_every=2,
    )
    sim.servo(2).temperature_c = 80
    sim.servo(4).vin_mv = 8000
    run_ticks([bus], 15, PERIOD)
    assert bus.transport_error is None
    health = bus.health
    assert health[1].over_temperature and health[1].temperature_c == 80
    assert health[3].voltage_out_of_range and health[3].voltage_mv == 8000
    assert not any(h.over_temperature for i, h in enumerate(health) if i != 1)
    assert not any(h.voltage_out_of_range for i, h in enumerate(health) if i != 3)
    assert all(h.responding for h in health)
    assert not math.isnan(health[0].voltage_mv)


def test_late_replies_never_make_the_driver_talk_over_the_servo(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(IDS)
    bus = make_bus(sim.port, joints_for(IDS), tick_period=PERIOD, echo=False)  # 50 ms timeout
    sim.inject(DelayReplies(FAULTY, PERIOD / 2))  # late, but well within the reply timeout
    run_ticks([bus], 15, PERIOD)
    serve_until([bus], time.monotonic() + 0.1)
    assert sim.collisions == 0
    assert all(h.responding for h in bus.health)
    assert _faulty(bus).replies_missed == 0
    np.testing.assert_allclose(
        [s.position_units for s in sim.servos], bus._map.to_units(targets_at(14, 6)), atol=1
    )



def test_reply_times_are_what_the_health_reports_and_date_the_silence(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(IDS)
    bus = make_bus(sim.port, joints_for(IDS), tick_period=PERIOD, echo=False, reply_timeout=TIMEOUT)
    first = _tick_until(bus, lambda: all(h.replies >= 3 for h in bus.health), 0)
    sim.inject(Silent(FAULTY))
    mine = FAULTY - 1

    def others_answered_thrice_since_the_silence() -> bool:
        _, unanswered, third_last = bus.reply_times()
        return bool((np.delete(third_last, mine) > unanswered[mine]).all())

    _tick_until(bus, others_answered_thrice_since_the_silence, first)
    last, unanswered, third_last = bus.reply_times()
    health = bus.health
    np.testing.assert_array_equal(last, [h.last_seen for h in health])
    np.testing.assert_array_equal(unanswered, [h.unanswered_since for h in health])
    np.testing.assert_array_equal(third_last, [h.third_last_seen for h in health])
    assert third_last[mine] < last[mine] < unanswered[mine]
