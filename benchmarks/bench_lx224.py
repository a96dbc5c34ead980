"""LX-224HV bus driver: sustained cycle rate against the wire-time limit and a lock-step baseline.

For 18 servos on 1, 2 and 3 buses at 115200 baud (issue 3, reference §5), the driver runs
a fixed-period loop at the tick it claims (``sustainable_rate``) for two cycles:

- ``stream``: every servo's MOVE_TIME_WRITE plus one read per bus per tick;
- ``full``: every servo written and every servo read each tick.

A cycle is a tick: all writes plus the reads the driver actually got answered in it
(``reads/tick``; fewer than planned when the host is slow to turn a reply around). Its
wire-time limit is its bytes at 86.8 µs each with zero latency (one bus: 180 bytes of
writes ≈ 15.6 ms, + 14 bytes per read), and ``drv/lim`` = cycles per second ÷ that limit:
the fraction of wire time the driver keeps busy. The lock-step baseline does the planned
cycle the way common Python servo libraries do (one ``write()`` per packet, then per read
write the request and block for its reply, bus after bus from one thread), as fast as it
can; ``drv/lock`` compares wire time kept busy. CPU per tick is the driver thread's CPU
time (``write`` plus the ``collect`` calls inside ``serve_until``).

The simulators run in a separate ``gaitd servo sim`` process (as a real bus is outside the
host), which reports the collisions it saw when stopped.

    python benchmarks/bench_lx224.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
import tty
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from drivers.lx224.bus import (
    DEFAULT_REPLY_LATENCY_S,
    LX224Bus,
    serve_until,
)
from drivers.lx224.joints import ServoJoint
from drivers.lx224.protocol import Command, encode_reply, encode_request
from drivers.lx224.timing import READ_REPLY_BYTES, READ_REQUEST_BYTES, byte_time, sustainable_rate

BAUD = 115200
N_SERVOS = 18
# Above the driver's 3 ms default: on a shared machine the simulator process is sometimes
# scheduled late by more than that, which would look like (and cause) a late reply.
REPLY_TIMEOUT_S = 0.01


@dataclass
class Row:
    buses: int
    cycle: str
    claimed_hz: float
    driver_hz: float
    reads_per_tick: float  # answered, per bus
    limit_hz: float  # for the bytes of the driver's average cycle
    lockstep_hz: float
    lockstep_limit_hz: float  # for the bytes of the planned cycle
    collisions: int
    missed: int
    cpu_median_us: float
    cpu_p99_us: float


class SimProcess:
    """``gaitd servo sim`` in a child process: the ports, then its counters when stopped."""

    def __init__(self, buses: int) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "firmware_host.verbs.servo_sim",  # = gaitd servo sim, quicker to start
                "--json",
                "--count",
                str(N_SERVOS),
                "--buses",
                str(buses),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self.proc.stdout is not None
        self.buses: list[dict[str, Any]] = json.loads(self.proc.stdout.readline())["buses"]

    def collisions(self) -> int:
        """Collisions so far on all its buses (asks with SIGUSR1)."""
        assert self.proc.stdout is not None
        self.proc.send_signal(signal.SIGUSR1)
        return sum(c["collisions"] for c in json.loads(self.proc.stdout.readline())["counters"])

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        self.proc.communicate(timeout=10)


def cycle_bytes(servos: int, reads: float) -> float:
    """Bytes one bus carries per cycle: a MOVE_TIME_WRITE per servo, 6 + 8 per read."""
    return servos * 10 + reads * (READ_REQUEST_BYTES + READ_REPLY_BYTES)


def joints(ids: list[int]) -> list[ServoJoint]:
    return [ServoJoint(servo_id=i, name=f"s{i}", lower=-1.0, upper=1.0) for i in ids]


def run_driver(
    sim: SimProcess, reads: int, ticks: int
) -> tuple[float, float, float, int, np.ndarray]:
    """Drive every bus for ``ticks`` at the period the driver claims; (claimed Hz, ticks
    whose writes went out per second, answered reads per tick per bus, replies missed,
    CPU seconds per tick)."""
    ids = [b["ids"] for b in sim.buses]
    report = sustainable_rate(max(len(i) for i in ids), 1.0, BAUD, DEFAULT_REPLY_LATENCY_S)
    period = report.write_s + DEFAULT_REPLY_LATENCY_S + reads * report.read_s
    buses = [
        LX224Bus(
            b["port"], joints(i), echo=False, tick_period=period, reply_timeout=REPLY_TIMEOUT_S
        )
        for b, i in zip(sim.buses, ids, strict=True)
    ]
    try:
        cpu = np.empty(ticks)
        deadline = start = time.monotonic()
        for k in range(ticks):
            c0 = time.thread_time()
            for bus in buses:
                bus.write(0.3 * np.sin(0.2 * k + np.arange(len(bus.positions))), time.monotonic())
            deadline += period
            serve_until(buses, deadline)
            cpu[k] = time.thread_time() - c0
        elapsed = time.monotonic() - start
        serve_until(buses, time.monotonic() + 3 * REPLY_TIMEOUT_S)  # the last replies
        sent = min(b.stats.batches_sent for b in buses)
        answered = min(b.stats.replies - b.stats.late_replies for b in buses)
        missed = sum(b.stats.replies_missed for b in buses)
        return 1.0 / period, sent / elapsed, answered / max(sent, 1), missed, cpu
    finally:
        for bus in buses:
            bus.close()


def run_lockstep(sim: SimProcess, reads: int, cycles: int) -> float:
    """The same cycle, one packet per write and one blocking round trip per read."""
    ports = [serial.serial_for_url(b["port"], baudrate=BAUD, timeout=0.05) for b in sim.buses]
    try:
        start = time.monotonic()
        rr = [0] * len(ports)
        for k in range(cycles):
            for p, (port, b) in enumerate(zip(ports, sim.buses, strict=True)):
                for i, servo_id in enumerate(b["ids"]):
                    pos = round(500 + 70 * np.sin(0.2 * k + i))
                    port.write(encode_request(servo_id, Command.MOVE_TIME_WRITE, pos, 20))
                for _ in range(reads):
                    servo_id = b["ids"][rr[p] % len(b["ids"])]
                    rr[p] += 1
                    port.write(encode_request(servo_id, Command.POS_READ))
                    port.read(READ_REPLY_BYTES)
        return cycles / (time.monotonic() - start)
    finally:
        for port in ports:
            port.close()


def hot_costs(n: int, blocks: int = 5) -> tuple[float, float]:
    """Driver CPU with warm caches [µs]: write() of 18 servos (with the read request behind
    it), and collect() of that read's reply; this function plays the pty's far end. The
    tick leaves room for exactly one read, so every iteration is one stream cycle. The
    best of ``blocks`` blocks of ``n`` (as timeit does: other processes only add time)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    ids = list(range(1, N_SERVOS + 1))
    period = sustainable_rate(N_SERVOS, 1.0, BAUD, DEFAULT_REPLY_LATENCY_S)
    bus = LX224Bus(
        os.ttyname(slave),
        joints(ids),
        echo=False,
        tick_period=period.write_s + DEFAULT_REPLY_LATENCY_S + 1.5 * period.read_s,
        telemetry_every=0,
    )
    try:
        target = np.full(N_SERVOS, 0.1)
        replies = [encode_reply(i, Command.POS_READ, 500) for i in ids]
        base = time.monotonic() + 100.0  # ahead of the clock: the wire is always free
        best = (np.inf, np.inf)
        for block in range(blocks):
            writes = collects = 0.0
            for k in range(block * n, (block + 1) * n):
                now = base + k
                t0 = time.perf_counter()
                bus.write(target, now)
                t1 = time.perf_counter()
                os.read(master, 4096)
                os.write(master, replies[k % N_SERVOS])  # the servo read after this batch
                t2 = time.perf_counter()
                bus.collect(now + 0.5)
                t3 = time.perf_counter()
                writes += t1 - t0
                collects += t3 - t2
            best = (min(best[0], writes / n * 1e6), min(best[1], collects / n * 1e6))
        assert bus.stats.replies == blocks * n and bus.stats.replies_missed == 0
        return best
    finally:
        bus.close()
        os.close(master)
        os.close(slave)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a short run (for the test)")
    args = parser.parse_args(argv)
    ticks = 6 if args.quick else 200
    bt = byte_time(BAUD)
    rows = []
    for n_buses in (1, 2, 3):
        per_bus = N_SERVOS // n_buses
        sim = SimProcess(n_buses)
        try:
            for cycle, reads in (("stream", 1), ("full", per_bus)):
                before = sim.collisions()
                claimed, ticks_hz, got, missed, cpu = run_driver(sim, reads, ticks)
                collisions = sim.collisions() - before
                lockstep = run_lockstep(sim, reads, max(5, ticks // 4))
                rows.append(
                    Row(
                        n_buses,
                        cycle,
                        claimed,
                        ticks_hz,
                        got,
                        1.0 / (cycle_bytes(per_bus, got) * bt),
                        lockstep,
                        1.0 / (cycle_bytes(per_bus, reads) * bt),
                        collisions,
                        missed,
                        float(np.median(cpu) * 1e6),
                        float(np.percentile(cpu, 99) * 1e6),
                    )
                )
        finally:
            sim.stop()
    write_us, collect_us = hot_costs(100 if args.quick else 400)
    print(
        f"LX-224HV driver, {N_SERVOS} servos at {BAUD} baud, {ticks} ticks per row "
        f"(reply latency allowance {DEFAULT_REPLY_LATENCY_S * 1e3:g} ms, timeout "
        f"{REPLY_TIMEOUT_S * 1e3:g} ms; simulator in its own process)"
    )
    head = (
        f"{'buses':>5} {'cycle':>6} {'claim Hz':>8} {'ticks/s':>7} {'reads/tick':>10} "
        f"{'limit Hz':>8} {'drv/lim':>7} {'lockstep Hz':>11} {'lock/lim':>8} {'drv/lock':>8} "
        f"{'coll':>4} {'missed':>6} {'CPU/tick median':>15} {'p99':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        drv = r.driver_hz / r.limit_hz
        lock = r.lockstep_hz / r.lockstep_limit_hz
        print(
            f"{r.buses:>5} {r.cycle:>6} {r.claimed_hz:>8.1f} {r.driver_hz:>7.1f} "
            f"{r.reads_per_tick:>10.1f} {r.limit_hz:>8.1f} {drv:>7.0%} {r.lockstep_hz:>11.1f} "
            f"{lock:>8.0%} {drv / lock:>8.2f} {r.collisions:>4} {r.missed:>6} "
            f"{r.cpu_median_us:>12.0f} µs {r.cpu_p99_us:>5.0f} µs"
        )
    print(
        f"hot (warm-cache) driver CPU: write() of 18 servos {write_us:.0f} µs, "
        f"collect() of its read's reply {collect_us:.0f} µs"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
