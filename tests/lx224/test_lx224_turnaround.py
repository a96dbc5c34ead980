"""Half-duplex turnaround of the real driver against a ``gaitd servo sim`` process.

The device side runs in its own process at real-time priority (as a real bus is outside
the host, and never descheduled), so that neither the test's threads nor a loaded machine
make the servos late; the simulator counts a collision whenever host bytes reach the wire
while a reply is on it.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from simproc import stopped_counters

from drivers.lx224.bus import DEFAULT_REPLY_LATENCY_S, LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.lx224.port import Transport
from drivers.lx224.timing import MOVE_BYTES, TurnaroundEstimate
from sim_stub.lx224_bus import SimServoBus
from sim_stub.lx224_faults import DelayReplies

StartSim = Callable[..., tuple[subprocess.Popen[str], list[Any]]]
MakeSim = Callable[..., SimServoBus]
N_SERVOS = 18
SLOW_S = 0.002  # extra reply delay of the slow bus's servos
TIMEOUT_S = 0.05
# The case is a 5 ms hold-up against the 3 ms default reply timeout (it fails the
# same way: 100 collisions in 100 ticks). Scaled up for the held-up test because a pty's
# own transfer runs in a kernel worker at normal priority, whatever the priority of the
# processes at its ends: between two SCHED_FIFO processes it took up to 0.8 ms on an idle
# host, up to 21 ms beside six CPU hogs, and up to 136 ms (p99.9 60 ms, 60,000
# transfers) while the suite ran on three workers, where the 50 ms timeout once missed a
# reply. What matters is that the hold-up exceeds the timeout.
HELD_UP_TIMEOUT_S = 0.3
HELD_UP_S = 0.35
PERIOD_S = 0.5
HELD_UP_TICKS = 10  # before the fix each tick's batch collided


def joints(ids: list[int]) -> list[ServoJoint]:
    return [ServoJoint(servo_id=i, name=f"s{i}", lower=-1.0, upper=1.0) for i in ids]


def run_ticks(bus: LX224Bus, ticks: int, period: float) -> int:
    """The service's tick reduced to the bus calls; returns how many ticks the host began
    a quarter period or more late (their batch may supersede a waiting one)."""
    deadline = time.monotonic()
    late = 0
    for k in range(ticks):
        late += time.monotonic() > deadline + period / 4
        bus.collect(time.monotonic())
        bus.write(0.3 * np.sin(0.2 * k + np.arange(N_SERVOS)), time.monotonic())
        deadline += period
        serve_until([bus], deadline)
    serve_until([bus], time.monotonic() + 2 * bus.reply_timeout)
    return late


def test_a_thread_held_up_before_its_write_never_transmits_into_a_reply(
    sim_process: StartSim, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 11.1: the port write of each tick's batch is held up longer than the reply
    timeout (preemption, a slow USB adapter) after the driver read its clock; the servos
    answer on time. A reply deadline dated from before the write passes while the reply
    is still to come, and the next request is sent into it. Dating the earliest possible
    reply from *after* the write would be as wrong the other way (a reply in time taken
    for a late one), so both bounds are checked: nothing missed, nothing late, nothing
    collided."""
    proc, (info,) = sim_process("--count", str(N_SERVOS))
    write = Transport.write

    def held_up(self: Transport, data: bytes) -> None:
        if len(data) >= N_SERVOS * MOVE_BYTES:  # the tick's batch of moves
            time.sleep(HELD_UP_S)
        write(self, data)

    monkeypatch.setattr(Transport, "write", held_up)
    bus = LX224Bus(
        info["port"],
        joints(info["ids"]),
        echo=False,
        tick_period=PERIOD_S,
        reply_timeout=HELD_UP_TIMEOUT_S,
    )
    try:
        late = run_ticks(bus, HELD_UP_TICKS, PERIOD_S)
    finally:
        bus.close()
    (counters,) = stopped_counters(proc)
    stats = bus.stats
    assert counters["collisions"] == 0, (counters, stats)
    assert stats.replies_missed == 0 and stats.late_replies == 0, stats
    assert stats.replies == stats.reads_sent >= HELD_UP_TICKS, stats
    assert stats.batches_superseded <= late, (stats, late)


def test_turnaround_is_measured_per_bus_and_reads_are_budgeted_from_it(
    make_sim: MakeSim,
) -> None:
    """Issue 11.2: a bus whose servos answer 2 ms after a request is planned with a 2 ms
    turnaround, not the fixed 0.3 ms allowance; a fast bus beside it keeps its own."""
    slow_sim, fast_sim = make_sim(range(1, 7)), make_sim(range(7, 13))
    for servo_id in range(1, 7):
        slow_sim.inject(DelayReplies(servo_id, SLOW_S))
    slow, fast = (
        LX224Bus(s.port, joints(ids), echo=False, tick_period=0.05, reply_timeout=TIMEOUT_S)
        for s, ids in ((slow_sim, list(range(1, 7))), (fast_sim, list(range(7, 13))))
    )
    try:
        assert slow.turnaround == fast.turnaround == DEFAULT_REPLY_LATENCY_S
        deadline = time.monotonic()
        for k in range(20):
            for bus in (slow, fast):
                bus.collect(time.monotonic())
                bus.write(0.2 * np.sin(0.2 * k + np.arange(6)), time.monotonic())
            deadline += 0.05
            serve_until([slow, fast], deadline)
        # Every sample of the slow bus is ≥ 2.1 ms (servo latency + the injected delay).
        assert slow.turnaround >= SLOW_S, slow.turnaround
        claim = slow.sustainable_rate(6, 0.05)
        assert claim.read_s == pytest.approx(14 * 10 / 115200 + slow.turnaround)
        assert fast.turnaround != slow.turnaround
    finally:
        slow.close()
        fast.close()


def test_a_stall_that_inflates_the_estimate_cannot_stop_the_reads(make_sim: MakeSim) -> None:
    """After replies 30 ms late, no read's budgeted reply fits a 40 ms tick behind its
    writes; the first read of each tick is still sent (planned with the prior), so the
    estimate comes back down and every servo is read again."""
    sim = make_sim(range(1, 7))
    bus = LX224Bus(
        sim.port, joints(list(range(1, 7))), echo=False, tick_period=0.04, reply_timeout=TIMEOUT_S
    )
    deadline = time.monotonic()

    def tick(k: int) -> None:
        nonlocal deadline
        bus.collect(time.monotonic())
        bus.write(0.2 * np.sin(0.2 * k + np.arange(6)), time.monotonic())
        deadline += 0.04
        serve_until([bus], deadline)

    try:
        for servo_id in range(1, 7):
            sim.inject(DelayReplies(servo_id, 0.03))
        # The estimate grows by at most GROWTH per in-time reply, about one a tick: five
        # or six ticks on a quiet host, more where a starved host misses some replies.
        k = 0
        while bus.turnaround < 0.02 and k < 100:
            tick(k)
            k += 1
        stalled = bus.turnaround
        assert stalled >= 0.02, (stalled, k, bus.stats)
        sim.clear_faults()
        replies = bus.stats.replies
        for later in range(k, k + 30):
            tick(later)
        assert bus.stats.replies >= replies + 30, bus.stats
        assert bus.turnaround < stalled / 2, (bus.turnaround, stalled)
        assert all(h.responding for h in bus.health), bus.health
    finally:
        bus.close()


def test_turnaround_estimate_follows_samples_and_bounds_one_outlier() -> None:
    est = TurnaroundEstimate(prior=3e-4, ceiling=0.05)
    assert est.budget == 3e-4 and est.samples == 0
    for _ in range(60):
        est.add(1e-3)
    assert est.mean == pytest.approx(1e-3, rel=1e-3) and est.budget == pytest.approx(1e-3, rel=0.01)
    est.add(0.04)  # one stall of the host: clipped to 4 × the budget
    assert est.mean == pytest.approx(1e-3 + (4e-3 - 1e-3) / 8, rel=0.01)
    for _ in range(40):
        est.add(1e-3)
    assert est.budget == pytest.approx(1e-3, rel=0.01)
    est.add(-5.0)  # a reply dated before its bytes can have left: no negative turnaround
    assert est.mean > 0
    with pytest.raises(ValueError, match="prior"):
        TurnaroundEstimate(prior=-1e-4, ceiling=0.05)
    with pytest.raises(ValueError, match="ceiling"):
        TurnaroundEstimate(prior=3e-4, ceiling=0.0)
