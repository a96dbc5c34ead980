"""The real driver against the simulated bus over real ptys: 18 servos on 1, 2 and 3 buses.

Timing margins are generous (``reply_timeout`` 50 ms) because the machine is shared: a
simulator thread that wakes late would otherwise look like a late servo.
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pytest
from simproc import stopped_counters

from drivers.errors import DeviceIOError, DeviceNotAvailableError
from drivers.lx224.bus import LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.lx224.protocol import UNIT_RAD
from sim_stub.lx224_bus import SimServoBus
from sim_stub.lx224_faults import DelayReplies, Echo, StrayBytes

MakeSim = Callable[..., SimServoBus]
StartSim = Callable[..., tuple[subprocess.Popen[str], list[Any]]]
TIMEOUT = 0.05


def joints_for(ids: Sequence[int], **overrides: float) -> list[ServoJoint]:
    return [
        ServoJoint(servo_id=i, name=f"joint{i}", lower=-1.0, upper=1.0, **overrides)  # type: ignore[arg-type]
        for i in ids
    ]


@pytest.fixture
def make_bus() -> Iterator[Callable[..., LX224Bus]]:
    buses: list[LX224Bus] = []

    def make(port: str, servos: Sequence[ServoJoint], **kwargs: object) -> LX224Bus:
        kwargs.setdefault("reply_timeout", TIMEOUT)
        bus = LX224Bus(port, servos, **kwargs)  # type: ignore[arg-type]
        buses.append(bus)
        return bus

    yield make
    for bus in buses:
        bus.close()


def targets_at(k: int, n: int) -> np.ndarray:
    return 0.4 * np.sin(0.15 * k + np.arange(n))


def run_ticks(
    buses: Sequence[LX224Bus],
    ticks: int,
    period: float,
    first: int = 0,
    late: list[int] | None = None,
) -> tuple[np.ndarray, ...]:
    """The service's tick, reduced to the bus calls; returns each bus's last targets.
    ``late`` collects the ticks that began a quarter period or more after their deadline
    (the host, not the driver, was late: their batch may have to supersede the last)."""
    deadline = time.monotonic()
    last: list[np.ndarray] = []
    for k in range(first, first + ticks):
        if late is not None and time.monotonic() > deadline + period / 4:
            late.append(k)
        last = []
        for bus in buses:
            bus.collect(time.monotonic())
            target = targets_at(k, len(bus.positions))
            bus.write(target, time.monotonic())
            last.append(target)
        deadline += period
        serve_until(buses, deadline)
    return tuple(last)


def hold_ticks(buses: Sequence[LX224Bus], targets: Sequence[np.ndarray], ticks: int,
               period: float) -> None:
    """Keep writing ``targets`` (one per bus) for ``ticks`` ticks, reading as usual."""
    deadline = time.monotonic()
    for _ in range(ticks):
        for bus, target in zip(buses, targets, strict=True):
            bus.collect(time.monotonic())
            bus.write(target, time.monotonic())
        deadline += period
        serve_until(buses, deadline)
    serve_until(buses, time.monotonic() + TIMEOUT)
    for bus in buses:
        bus.collect(time.monotonic())


def split(n: int, buses: int) -> list[list[int]]:
    per = n // buses
    return [list(range(1 + b * per, 1 + (b + 1) * per)) for b in range(buses)]


def _served(sim_process: StartSim, n_buses: int) -> tuple[subprocess.Popen[str], list[Any]]:
    """18 servos (IDs 1–18) on ``n_buses`` buses in a ``gaitd servo sim`` process: outside
    this process and its GIL, at real-time priority where allowed, so that a loaded
    machine does not run the servos late. (A simulator thread woken late reads requests
    the host sent apart as one burst, and counts the host's next request as sent into
    the reply it had not yet given: a collision no real bus would have.)"""
    proc, buses = sim_process("--count", "18", "--buses", str(n_buses))
    assert [b["ids"] for b in buses] == split(18, n_buses)
    return proc, buses


@pytest.mark.parametrize("n_buses", [1, 2, 3])
def test_eighteen_servos_follow_targets_on_one_two_three_buses(
    sim_process: StartSim, make_bus: Callable[..., LX224Bus], n_buses: int
) -> None:
    proc, served = _served(sim_process, n_buses)
    period = 0.03
    threads = threading.active_count()
    buses = [make_bus(b["port"], joints_for(b["ids"]), tick_period=period) for b in served]
    assert threading.active_count() == threads, "the driver starts no threads"
    assert not any(b.echo for b in buses)
    late: list[int] = []
    last = run_ticks(buses, 30, period, late=late)
    # Let a deferred last batch go out, and the servos finish it (move time = one tick);
    # then hold the last targets for a full sweep of reads.
    serve_until(buses, time.monotonic() + TIMEOUT + 2 * period)
    before = [b.stats.batches_sent for b in buses]
    hold_ticks(buses, last, 18 // n_buses + 2, period)
    counters = stopped_counters(proc)
    for bus, target, sent, seen in zip(buses, last, before, counters, strict=True):
        assert np.abs(bus.positions - target).max() <= 1.5 * UNIT_RAD, (bus.stats, seen)
        assert all(h.responding for h in bus.health), bus.health
        assert bus.stats.replies >= 18 // n_buses
        assert seen["collisions"] == 0, seen
        # Every tick's batch goes out, but for the last one (still on the wire at the end)
        # and for a tick that followed a late one (newer targets replace waiting ones).
        assert sent >= 29 - len(late), (bus.stats, late)


@pytest.mark.parametrize("n_buses", [1, 3])
def test_no_collisions_at_the_highest_rate_the_driver_claims(
    sim_process: StartSim, make_bus: Callable[..., LX224Bus], n_buses: int
) -> None:
    proc, served = _served(sim_process, n_buses)
    ids = served[0]["ids"]
    probe = make_bus(served[0]["port"], joints_for(ids), echo=False)
    claim = probe.sustainable_rate(len(ids), 1.0)
    probe.close()
    period = 1.0 / claim.full_cycle_rate_hz  # writes and a read of every servo, every tick
    assert probe.sustainable_rate(len(ids), period).reads_per_tick == len(ids)
    buses = [make_bus(b["port"], joints_for(b["ids"]), tick_period=period, echo=False)
             for b in served]
    run_ticks(buses, 20, period)
    counters = stopped_counters(proc)
    for bus, seen in zip(buses, counters, strict=True):
        assert seen["collisions"] == 0, seen
        # How many reads fit depends on this machine's load (the benchmark measures it);
        # every servo must have been read, and nothing sent may have gone unanswered.
        assert all(h.responding for h in bus.health), bus.health
        assert bus.stats.replies >= bus.stats.reads_sent - 2


def test_sustainable_rate_is_computed_from_byte_counts(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim([1])
    bus = make_bus(sim.port, joints_for([1]), reply_latency=0.0)
    report = bus.sustainable_rate(18, 0.02)
    assert report.write_s == pytest.approx(180 * 10 / 115200)  # 15.6 ms
    assert report.max_tick_rate_hz == pytest.approx(64.0)
    assert report.wire_limit_full_cycle_hz == pytest.approx(115200 / 4320)  # 432 bytes, 26.7 Hz
    assert report.reads_per_tick == 3  # (20 − 15.625) ms / 1.215 ms
    assert bus.sustainable_rate(18, 0.01).reads_per_tick == 0
    assert not bus.sustainable_rate(18, 0.01).writes_fit


def test_units_sign_center_and_limits(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim([1, 2])
    servos = [
        ServoJoint(servo_id=1, name="a", center_units=600, sign=-1, lower=-0.5, upper=0.5),
        ServoJoint(servo_id=2, name="b", lower=-0.2, upper=0.3),
    ]
    bus = make_bus(sim.port, servos, tick_period=0.02, echo=False)
    bus.write(np.array([0.25, 2.0]), time.monotonic())
    time.sleep(0.25)
    assert sim.servo(1).position_units == round(600 - 0.25 / UNIT_RAD)
    assert sim.servo(2).position_units == round(500 + 0.3 / UNIT_RAD), "clamped to upper"
    measured = bus.read_all_positions(0.5)
    assert measured == pytest.approx([0.25, 0.3], abs=UNIT_RAD)


def test_bad_targets_are_refused_and_nothing_is_sent(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim([1, 2])
    bus = make_bus(sim.port, joints_for([1, 2]), echo=False)
    time.sleep(0.02)
    heard = sim.frames_heard
    with pytest.raises(ValueError, match="expected 2 targets"):
        bus.write(np.zeros(3), time.monotonic())
    with pytest.raises(ValueError, match="joint2"):
        bus.write(np.array([0.0, np.nan]), time.monotonic())
    time.sleep(0.02)
    assert sim.frames_heard == heard and bus.stats.bytes_sent == 0


def test_bad_configuration_is_refused_before_opening(tmp_path: object) -> None:
    with pytest.raises(ValueError, match="used twice"):
        LX224Bus("/nonexistent", joints_for([1, 1]))
    with pytest.raises(ValueError, match="sign"):
        ServoJoint(servo_id=1, name="x", sign=2, lower=-1, upper=1)
    with pytest.raises(ValueError, match="lower < upper"):
        ServoJoint(servo_id=1, name="x", lower=1, upper=-1)
    with pytest.raises(ValueError, match="servo_id"):
        ServoJoint(servo_id=254, name="x", lower=-1, upper=1)
    with pytest.raises(ValueError, match="echo"):
        LX224Bus("/nonexistent", joints_for([1]), echo="yes")  # type: ignore[arg-type]


def test_missing_or_busy_port_is_a_clear_error(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    with pytest.raises(DeviceNotAvailableError, match="/dev/ttyNOPE"):
        LX224Bus("/dev/ttyNOPE", joints_for([1]))
    sim = make_sim([1])
    make_bus(sim.port, joints_for([1]), echo=False)
    with pytest.raises(DeviceNotAvailableError, match="cannot open"):
        LX224Bus(sim.port, joints_for([1]), echo=False)


def test_echoing_adapter_is_detected_and_its_echo_never_taken_for_a_reply(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 7), echo=True)
    bus = make_bus(sim.port, joints_for(range(1, 7)), tick_period=0.02)
    assert bus.echo is True
    run_ticks([bus], 10, 0.02)
    assert bus.stats.echo_frames >= 10 * 6
    assert all(h.responding for h in bus.health)
    assert bus.stats.invalid_positions == 0 and sim.collisions == 0
    plain = make_sim([1])
    assert make_bus(plain.port, joints_for([1])).echo is False


def test_echo_appearing_and_stray_bytes_mid_run_are_survived(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 7))
    bus = make_bus(sim.port, joints_for(range(1, 7)), tick_period=0.02, echo=False)
    run_ticks([bus], 5, 0.02)
    sim.inject(Echo(True))
    sim.inject(StrayBytes(b"\x55\x55\x01\x05\x1c\x00\x55\x00\x55\x55\xfe"))
    replies = bus.stats.replies
    run_ticks([bus], 10, 0.02, first=5)
    assert bus.stats.replies >= replies + 10
    assert bus.stats.discarded_bytes > 0 and bus.stats.echo_frames > 0
    assert all(h.responding for h in bus.health)


def test_load_and_unload_all_in_one_write(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 5))
    bus = make_bus(sim.port, joints_for(range(1, 5)), echo=False)
    bus.load_all()
    time.sleep(0.02)
    assert all(s.loaded for s in sim.servos)
    assert bus.stats.bytes_sent == 4 * 7
    bus.unload_all()
    bus.close()  # a queued torque command still goes out before the port closes
    time.sleep(0.02)
    assert not any(s.loaded for s in sim.servos)


def test_unload_drops_targets_still_waiting_for_the_bus(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 3))
    sim.inject(DelayReplies(1, 0.1))  # keeps the bus busy with a reply due
    bus = make_bus(sim.port, joints_for(range(1, 3)), tick_period=0.5, echo=False)
    bus.read_only(time.monotonic())  # a read to servo 1 is now pending for 100 ms
    bus.write(np.array([0.5, 0.5]), time.monotonic())  # deferred behind it
    bus.unload_all()
    serve_until([bus], time.monotonic() + 0.3)
    assert bus.stats.batches_sent == 0 and bus.stats.batches_superseded == 1
    assert not any(s.loaded for s in sim.servos)
    assert [s.position_units for s in sim.servos] == [500, 500]


def test_read_all_positions_reports_silence_as_nan(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim([1, 3], positions=[400, 700])
    bus = make_bus(sim.port, joints_for([1, 2, 3]), echo=False)
    got = bus.read_all_positions(0.5)
    assert got[0] == pytest.approx(-100 * UNIT_RAD)
    assert np.isnan(got[1])
    assert got[2] == pytest.approx(200 * UNIT_RAD)
    health = bus.health
    assert health[1].replies_missed == 1 and not health[1].responding
    assert np.isnan(health[1].last_seen) and not np.isnan(health[0].last_seen)


def test_port_failure_mid_run_becomes_status_not_an_exception(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 4))
    bus = make_bus(sim.port, joints_for(range(1, 4)), tick_period=0.02, echo=False)
    run_ticks([bus], 3, 0.02)
    sim.close()
    run_ticks([bus], 3, 0.02)
    assert bus.transport_error is not None
    assert not any(h.responding for h in bus.health)
    with pytest.raises(DeviceIOError):
        bus.read_all_positions(0.1)


def test_read_only_ticks_read_positions_and_command_nothing(
    make_sim: MakeSim, make_bus: Callable[..., LX224Bus]
) -> None:
    sim = make_sim(range(1, 5), positions=[450, 500, 550, 600])
    bus = make_bus(sim.port, joints_for(range(1, 5)), tick_period=0.02, echo=False)
    deadline = time.monotonic()
    for _ in range(5):
        bus.collect(time.monotonic())
        bus.read_only(time.monotonic())
        deadline += 0.02
        serve_until([bus], deadline)
    assert bus.positions == pytest.approx(np.array([-50, 0, 50, 100]) * UNIT_RAD)
    assert not any(s.loaded for s in sim.servos), "no move was sent"
    assert bus.stats.batches_sent == 0 and bus.stats.replies >= 4
