"""Half-duplex turnaround of the real driver against a ``gaitd servo sim`` process.

The device side runs in its own process at real-time priority (as a real bus is outside
the host, and never descheduled), so that neither the test's threads nor a loaded machine
make the servos late; the simulator counts a collision whenever host bytes reach the wire
while a reply is on it.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from drivers.lx224.bus import LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.lx224.port import Transport
from drivers.lx224.timing import MOVE_BYTES

StartSim = Callable[..., tuple[subprocess.Popen[str], list[Any]]]
N_SERVOS = 18
HELD_UP_S = 0.005  # the case: longer than the default reply timeout (3 ms)
PERIOD_S = 0.03


def joints(ids: list[int]) -> list[ServoJoint]:
    return [ServoJoint(servo_id=i, name=f"s{i}", lower=-1.0, upper=1.0) for i in ids]


def stopped_counters(proc: subprocess.Popen[str]) -> list[dict[str, Any]]:
    """Stop the simulator; its per-bus counters (collisions, replies_sent, …)."""
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    counters: list[dict[str, Any]] = json.loads(out.splitlines()[-1])["stopped"]
    return counters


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
    """Issue 11.1: the port write of each tick's batch is held up 5 ms, longer than the
    default reply timeout (preemption, a slow USB adapter), after the driver read its
    clock; the servos answer on time. A reply deadline dated from before the write passes
    while the reply is still to come, and the next request is sent into it. Dating the
    earliest possible reply from *after* the write would be as wrong the other way (a
    reply in time taken for a late one), so both bounds are checked: nothing missed, nothing
    late, nothing collided."""
    proc, (info,) = sim_process("--count", str(N_SERVOS))
    write = Transport.write

    def held_up(self: Transport, data: bytes) -> None:
        if len(data) >= N_SERVOS * MOVE_BYTES:  # the tick's batch of moves
            time.sleep(HELD_UP_S)
        write(self, data)

    monkeypatch.setattr(Transport, "write", held_up)
    bus = LX224Bus(info["port"], joints(info["ids"]), echo=False, tick_period=PERIOD_S)
    try:
        late = run_ticks(bus, 100, PERIOD_S)
    finally:
        bus.close()
    (counters,) = stopped_counters(proc)
    stats = bus.stats
    assert counters["collisions"] == 0, (counters, stats)
    assert stats.replies_missed == 0 and stats.late_replies == 0, stats
    assert stats.replies == stats.reads_sent >= 100, stats
    assert stats.batches_superseded <= late, (stats, late)
