"""Every injected fault is detected, and the other eleven motors keep running.

Four legs of three motors (12 on 4 virtual buses), driven tick by tick; one fault at a
time on leg 1. The loop never sees an exception.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from mitcan_rig import Rig, RigFactory

from drivers.mit_can import BusHealth, DriverHealth, MotorHealth
from sim_stub.mit_motor import BusError, SimHostAdapter

FAULTY_LEG = 1
TICKS = 25


def _walking(rig: RigFactory, adapter: bool = False) -> tuple[Rig, float]:
    r = rig(n_legs=4, adapter=adapter)
    r.enable()
    return r, r.run(0.0, 10)


def _others_fine(r: Rig, skip_leg: int, skip_id: int | None = None) -> None:
    """Every motor but the faulty ones: responding, nothing missed or late, no fault."""
    for i, leg in enumerate(r.legs):
        health = leg.driver.health
        for m in health.motors:
            if i == skip_leg and (skip_id is None or m.can_id == skip_id):
                continue
            assert m.responding and m.missed == 0 and m.late == 0 and m.fault is None, m
        if i != skip_leg:
            assert health.ok
            assert health.bus.error_frames == 0 and health.bus.send_errors == 0


def _motor(health: DriverHealth, can_id: int) -> MotorHealth:
    return next(m for m in health.motors if m.can_id == can_id)


def test_silent_motor_is_flagged_and_recovers(rig: RigFactory) -> None:
    r, now = _walking(rig)
    r.legs[FAULTY_LEG].sim.inject(2, silent=True)
    now = r.run(now, TICKS)
    m = _motor(r.legs[FAULTY_LEG].driver.health, 2)
    # The first collect still brings the reply to the burst sent before the fault.
    assert not m.responding and m.consecutive_silent == TICKS - 1 and m.missed == TICKS - 1
    assert not r.legs[FAULTY_LEG].driver.health.ok
    _others_fine(r, FAULTY_LEG, skip_id=2)
    r.legs[FAULTY_LEG].sim.inject(2, silent=False)
    r.run(now, 3)
    m = _motor(r.legs[FAULTY_LEG].driver.health, 2)
    # ... and the first one after it finds no reply to the burst sent while silent.
    assert m.responding and m.missed == TICKS and m.consecutive_silent == 0


def test_reply_times_are_what_the_health_reports_and_date_the_silence(
    rig: RigFactory,
) -> None:
    r, now = _walking(rig)
    driver = r.legs[FAULTY_LEG].driver
    driver.collect(now)  # the fault leaves the burst already answered as it is
    _, waiting, _ = driver.reply_times()
    assert np.isnan(waiting).all()
    r.legs[FAULTY_LEG].sim.inject(2, silent=True)
    r.run(now, TICKS)
    last, waiting, third_last = driver.reply_times()
    motors = driver.health.motors
    assert last.tolist() == [m.last_reply for m in motors]
    assert third_last.tolist() == [m.third_last_reply for m in motors]
    assert waiting.tolist() == [m.waiting_since for m in motors]
    assert (waiting[[0, 2]] > waiting[1]).all()  # only the latest burst is unanswered there
    # The others answered three times after the silent motor's oldest unanswered burst.
    assert (third_last[[0, 2]] > waiting[1]).all() and third_last[1] < waiting[1]


def test_error_code_becomes_a_named_fault(rig: RigFactory) -> None:
    r, now = _walking(rig)
    r.legs[FAULTY_LEG].sim.inject(3, error_code=1, temperature=95)
    r.run(now, 3)
    health = r.legs[FAULTY_LEG].driver.health
    m = _motor(health, 3)
    assert (m.error_code, m.fault, m.temperature) == (1, "over-temperature", 95)
    assert m.responding and not health.ok
    _others_fine(r, FAULTY_LEG, skip_id=3)


def test_delayed_replies_count_as_missed_then_late(rig: RigFactory) -> None:
    r, now = _walking(rig)
    sim = r.legs[FAULTY_LEG].sim
    sim.inject(1, delay=2.5 * 0.002)  # replies come two to three ticks after their burst
    now = r.run(now, TICKS)
    m = _motor(r.legs[FAULTY_LEG].driver.health, 1)
    assert m.missed >= 2 and m.responding
    sim.inject(1, delay=0.0)  # the backlog now arrives together with fresh replies
    r.run(now, 5)
    m = _motor(r.legs[FAULTY_LEG].driver.health, 1)
    assert m.late >= 1
    _others_fine(r, FAULTY_LEG, skip_id=1)


def test_bus_off_is_reported_until_restart(rig: RigFactory) -> None:
    r, now = _walking(rig)
    leg = r.legs[FAULTY_LEG]
    leg.sim.inject_bus_error("bus_off")
    now = r.run(now, TICKS)
    health = leg.driver.health
    assert health.bus.bus_off and health.bus.bus_off_events == 1 and not health.ok
    assert not any(m.responding for m in health.motors)
    _others_fine(r, FAULTY_LEG)
    leg.sim.inject_bus_error("restarted")
    r.run(now, 3)
    health = leg.driver.health
    assert not health.bus.bus_off and health.bus.error_frames == 2
    assert all(m.responding for m in health.motors)


@pytest.mark.parametrize(
    ("kind", "check"),
    [
        ("error_passive", lambda b: b.error_passive),
        ("ack", lambda b: b.ack_errors == 1),
    ],
)
def test_error_frames_are_classified(
    rig: RigFactory, kind: BusError, check: Callable[[BusHealth], bool]
) -> None:
    r, now = _walking(rig)
    r.legs[FAULTY_LEG].sim.inject_bus_error(kind)
    now = r.run(now, 3)
    bus = r.legs[FAULTY_LEG].driver.health.bus
    assert bus.error_frames == 1 and check(bus) and not bus.bus_off
    assert all(m.responding for m in r.legs[FAULTY_LEG].driver.health.motors)
    if kind == "error_passive":
        r.legs[FAULTY_LEG].sim.inject_bus_error("error_active")
        r.run(now, 2)
        assert not r.legs[FAULTY_LEG].driver.health.bus.error_passive
    _others_fine(r, FAULTY_LEG)


def test_enobufs_is_counted_and_the_loop_goes_on(rig: RigFactory) -> None:
    r, now = _walking(rig, adapter=True)
    adapter = r.legs[FAULTY_LEG].host
    assert isinstance(adapter, SimHostAdapter)
    adapter.fail_sends(4)  # the next burst (3 frames) and the first frame of the one after
    now = r.run(now, TICKS)
    health = r.legs[FAULTY_LEG].driver.health
    assert health.bus.send_errors == 4 and health.bus.enobufs == 4
    assert "No buffer space" in (health.bus.last_error or "")
    assert [m.missed for m in health.motors] == [2, 1, 1]
    assert health.ok  # a transient: every motor answers again
    for i, leg in enumerate(r.legs):
        if i != FAULTY_LEG:
            assert leg.driver.health.ok and leg.driver.health.bus.send_errors == 0


def test_interface_down_is_counted_and_survived(rig: RigFactory) -> None:
    r, now = _walking(rig, adapter=True)
    adapter = r.legs[FAULTY_LEG].host
    assert isinstance(adapter, SimHostAdapter)
    adapter.set_down(True)
    now = r.run(now, 5)
    health = r.legs[FAULTY_LEG].driver.health
    assert health.bus.recv_errors == 5 and health.bus.send_errors == 15
    assert not any(m.responding for m in health.motors)
    _others_fine(r, FAULTY_LEG)
    adapter.set_down(False)
    r.run(now, 3)
    assert r.legs[FAULTY_LEG].driver.health.ok


def test_walking_continues_on_the_healthy_legs_during_a_fault(rig: RigFactory) -> None:
    r, now = _walking(rig)
    r.legs[FAULTY_LEG].sim.inject(2, silent=True)
    targets = [leg.hold() + np.array([0.1, 0.1, 0.1]) for leg in r.legs]
    r.run(now, 300, targets)
    for i, leg in enumerate(r.legs):
        if i != FAULTY_LEG:
            np.testing.assert_allclose(leg.driver.positions, targets[i], atol=0.02)
