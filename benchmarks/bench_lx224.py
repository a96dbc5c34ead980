"""LX-224HV bus driver: position sweeps and cycles against the wire ceiling and a lock-step loop.

For 18 servos on 1, 2 and 3 buses at 115200 baud (issues 3 and 11, docs/ref/lx224hv.md §5), two
cycles, each run two ways on the same simulated buses:

- ``stream``: every servo's MOVE_TIME_WRITE plus one position read per bus per cycle;
- ``full``: every servo written and every servo's position read per cycle (a sweep).

``lockstep`` is the baseline: the loop of pylx16a and most Python servo libraries, one
``write()`` per packet, then per read write the request and block until its 8-byte reply
is in, checksum checked, bus after bus from one thread, as fast as it can. ``driver`` is
``LX224Bus`` at the tick it claims for the cycle from the turnaround it measured during a
warm-up (``sustainable_rate``), served by ``serve_until``; reads are positions only
(``telemetry_every=0``), as in the lock-step loop.

``cycles/s`` counts cycles whose writes went out, ``sweeps/s`` position reads answered per
servo and second; ``ceiling`` is the cycle's bytes at 86.8 µs each with zero latency (one
bus, full: 180 + 18 × 14 bytes = 37.5 ms, 26.7 Hz) and ``/ceil`` the rate of the cycle's
figure of merit (stream: cycles/s, full: sweeps/s) against it; ``/lock`` the same against
the lock-step loop. ``turn`` is the driver's measured turnaround per read (the budget it
plans with). CPU per tick is the driver thread's CPU time per tick. ``coll`` counts
collisions the simulator saw, ``missed`` replies that never came in time (lock-step: short
reads).

Below the table, the transport's own share: one byte's round trip over a pty to an echo
process (the simulator's transport, at its priority), and the full sweep one bus could
reach if the host took no time at all beyond that round trip and the servo latency: the
attainable rate here, which the ceiling's zero latency is not.

The simulated servos run in a child process (as a real bus is outside the host), at
real-time priority where this user may, with ``--latency-us`` servo latency (default 150).

    python benchmarks/bench_lx224.py [--quick] [--latency-us 150]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
import tty
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from drivers.lx224.bus import DEFAULT_REPLY_LATENCY_S, LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.lx224.protocol import LxCommand, MoveBatch, encode_reply, encode_request
from drivers.lx224.timing import (
    MOVE_BYTES,
    READ_REPLY_BYTES,
    READ_REQUEST_BYTES,
    byte_time,
    sustainable_rate,
)
from drivers.lx224.wire import checksum
from sim_stub.lx224_bus import SimServoBus

BAUD = 115200
N_SERVOS = 18
# How long a reply may be late before it counts as missed, for both loops (the lock-step
# loop's pyserial read timeout). Far above the driver's 3 ms default: on a loaded machine
# the pty's transfer (a kernel worker, not real-time like the simulator) is at times
# 50 ms late, which is no servo's doing. A longer wait changes no rate, only what counts.
REPLY_TIMEOUT_S = 0.2


@dataclass
class Row:
    buses: int
    cycle: str
    loop: str
    cycles_hz: float
    sweeps_hz: float
    ceiling_hz: float
    turnaround_us: float
    collisions: int
    missed: int
    cpu_median_us: float
    cpu_p99_us: float

    @property
    def merit_hz(self) -> float:
        """What the cycle is for: stream = cycles/s, full = sweeps/s."""
        return self.cycles_hz if self.cycle == "stream" else self.sweeps_hz


def _realtime() -> None:
    """SCHED_FIFO 1 where this user may (the simulated bus is outside the host)."""
    with contextlib.suppress(OSError):
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))


def serve_echo(path: str) -> int:
    """The child process of :func:`pty_round_trip`: echo every byte on ``path`` until 'q'."""
    _realtime()
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)  # flushes pending input: the parent sends only after the line below
    print("ready", flush=True)
    try:
        while (data := os.read(fd, 64)) != b"q":
            os.write(fd, data)
    finally:
        os.close(fd)
    return 0


def pty_round_trip(samples: int) -> tuple[float, float]:
    """Median and p99 [s] of one byte's round trip over a pty to an echo process, read
    with select() as the driver reads."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    echo = subprocess.Popen([sys.executable, __file__, "--echo", os.ttyname(slave)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout is not None and echo.stdout.readline() == "ready\n"
        trips = np.empty(samples)
        for k in range(samples):
            start = time.perf_counter()
            os.write(master, b"x")
            if not select.select([master], [], [], 1.0)[0]:
                raise RuntimeError("the echo process did not answer within 1 s")
            os.read(master, 64)
            trips[k] = time.perf_counter() - start
            time.sleep(0.0005)
        os.write(master, b"q")
        echo.wait(timeout=10)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
        os.close(master)
        os.close(slave)
    return float(np.median(trips)), float(np.percentile(trips, 99))


def serve_device(buses: int, latency_s: float) -> int:
    """The child process: simulated servos on ``buses`` ptys until SIGINT; SIGUSR1 prints
    the collisions so far (one JSON line)."""
    _realtime()  # the simulator threads started below inherit it
    per = N_SERVOS // buses
    groups = [list(range(1 + b * per, 1 + (b + 1) * per)) for b in range(buses)]
    sims = [SimServoBus(ids, latency_s=latency_s) for ids in groups]
    wake, stop = threading.Event(), threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        if signum == signal.SIGINT:
            stop.set()
        wake.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGUSR1, on_signal)
    try:
        for sim in sims:
            sim.start()
        ports = [{"port": s.port, "ids": ids} for s, ids in zip(sims, groups, strict=True)]
        print(json.dumps({"buses": ports}), flush=True)
        while not stop.is_set():
            wake.wait()
            wake.clear()
            print(json.dumps({"collisions": sum(s.collisions for s in sims)}), flush=True)
    finally:
        for sim in sims:
            sim.close()
    return 0


class Device:
    """The child process of :func:`serve_device`: its ports, then its collision count."""

    def __init__(self, buses: int, latency_s: float) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--device",
                str(buses),
                "--latency-us",
                str(latency_s * 1e6),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self.proc.stdout is not None
        self.buses: list[dict[str, Any]] = json.loads(self.proc.stdout.readline())["buses"]

    def collisions(self) -> int:
        assert self.proc.stdout is not None
        self.proc.send_signal(signal.SIGUSR1)
        count: int = json.loads(self.proc.stdout.readline())["collisions"]
        return count

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        self.proc.communicate(timeout=10)


def ceiling_hz(servos: int, reads: int) -> float:
    """Cycles per second one bus carries at zero latency: a MOVE_TIME_WRITE per servo,
    6 + 8 bytes per read."""
    return 1.0 / (
        (servos * MOVE_BYTES + reads * (READ_REQUEST_BYTES + READ_REPLY_BYTES)) * byte_time(BAUD)
    )


def joints(ids: list[int]) -> list[ServoJoint]:
    return [ServoJoint(servo_id=i, name=f"s{i}", lower=-1.0, upper=1.0) for i in ids]


def drive(buses: list[LX224Bus], period: float, ticks: int, first: int = 0) -> np.ndarray:
    """``ticks`` ticks at ``period`` [s]; the driver thread's CPU seconds per tick."""
    cpu = np.empty(ticks)
    deadline = time.monotonic()
    for k in range(ticks):
        c0 = time.thread_time()
        for bus in buses:
            bus.collect(time.monotonic())
            n = len(bus.positions)
            bus.write(0.3 * np.sin(0.2 * (first + k) + np.arange(n)), time.monotonic())
        deadline += period
        serve_until(buses, deadline)
        cpu[k] = time.thread_time() - c0
    return cpu


def drain(buses: list[LX224Bus]) -> None:
    """Serve until no bus waits for a reply or has bytes queued (at most two timeouts)."""
    end = time.monotonic() + 2 * REPLY_TIMEOUT_S
    while any(b.wake_at < float("inf") for b in buses) and time.monotonic() < end:
        serve_until(buses, min(end, time.monotonic() + 0.002))


def run_driver(device: Device, cycle: str, ticks: int) -> Row:
    """Warm up at the claim made from the prior turnaround, then run ``ticks`` at the
    claim made from the measured one."""
    groups = [b["ids"] for b in device.buses]
    per_bus = len(groups[0])
    reads = 1 if cycle == "stream" else per_bus

    def period_for(bus: LX224Bus) -> float:
        r = bus.sustainable_rate(per_bus, 1.0)
        return r.write_s + bus.turnaround + reads * r.read_s

    buses = [
        LX224Bus(
            b["port"],
            joints(ids),
            echo=False,
            tick_period=1.0,
            telemetry_every=0,
            reply_timeout=REPLY_TIMEOUT_S,
        )
        for b, ids in zip(device.buses, groups, strict=True)
    ]
    try:
        for bus in buses:
            bus.tick_period = period_for(bus)
        drive(buses, max(b.tick_period for b in buses), max(20, ticks // 4))
        drain(buses)
        period = max(period_for(b) for b in buses)
        for bus in buses:
            bus.tick_period = period
        before = [b.stats for b in buses]
        collisions = device.collisions()
        start = time.monotonic()
        cpu = drive(buses, period, ticks, first=10_000)
        elapsed = time.monotonic() - start
        drain(buses)  # the last replies
        collisions = device.collisions() - collisions
        after = [b.stats for b in buses]
        sent = min(a.batches_sent - b.batches_sent for a, b in zip(after, before, strict=True))
        answered = min(
            (a.replies - a.late_replies) - (b.replies - b.late_replies)
            for a, b in zip(after, before, strict=True)
        )
        missed = sum(
            a.replies_missed - b.replies_missed for a, b in zip(after, before, strict=True)
        )
        return Row(
            len(buses),
            cycle,
            "driver",
            sent / elapsed,
            answered / per_bus / elapsed,
            ceiling_hz(per_bus, reads),
            max(b.turnaround for b in buses) * 1e6,
            collisions,
            missed,
            float(np.median(cpu) * 1e6),
            float(np.percentile(cpu, 99) * 1e6),
        )
    finally:
        for bus in buses:
            bus.close()


def run_lockstep(device: Device, cycle: str, cycles: int) -> Row:
    """The pylx16a loop: per servo one write() of its move, then per read the request and
    a blocking read of the reply, checked, before the next; bus after bus."""
    ports = [
        serial.serial_for_url(b["port"], baudrate=BAUD, timeout=REPLY_TIMEOUT_S)
        for b in device.buses
    ]
    per_bus = len(device.buses[0]["ids"])
    reads = 1 if cycle == "stream" else per_bus
    moves = [MoveBatch(b["ids"], 20) for b in device.buses]
    requests = [[encode_request(i, LxCommand.POS_READ) for i in b["ids"]] for b in device.buses]
    short = answered = 0
    try:
        collisions = device.collisions()
        cpu = np.empty(cycles)
        rr = [0] * len(ports)
        start = time.monotonic()
        for k in range(cycles):
            c0 = time.thread_time()
            for p, port in enumerate(ports):
                units = [round(500 + 70 * np.sin(0.2 * k + i)) for i in range(per_bus)]
                frames = moves[p].encode(units)
                for i in range(per_bus):
                    port.write(frames[i * MOVE_BYTES : (i + 1) * MOVE_BYTES])
                for _ in range(reads):
                    port.write(requests[p][rr[p] % per_bus])
                    rr[p] += 1
                    reply = port.read(READ_REPLY_BYTES)
                    if len(reply) != READ_REPLY_BYTES or checksum(reply[2:-1]) != reply[-1]:
                        short += 1
                    else:
                        answered += 1
            cpu[k] = time.thread_time() - c0
        elapsed = time.monotonic() - start
        return Row(
            len(ports),
            cycle,
            "lockstep",
            cycles / elapsed,
            answered / len(ports) / per_bus / elapsed,
            ceiling_hz(per_bus, reads),
            float("nan"),
            device.collisions() - collisions,
            short,
            float(np.median(cpu) * 1e6),
            float(np.percentile(cpu, 99) * 1e6),
        )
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
        replies = [encode_reply(i, LxCommand.POS_READ, 500) for i in ids]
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
    parser.add_argument(
        "--latency-us", type=float, default=150.0, help="simulated servo latency (µs)"
    )
    parser.add_argument("--device", type=int, metavar="BUSES", help=argparse.SUPPRESS)
    parser.add_argument("--echo", metavar="PTY", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    latency = args.latency_us * 1e-6
    if args.device is not None:
        return serve_device(args.device, latency)
    if args.echo is not None:
        return serve_echo(args.echo)
    ticks = 10 if args.quick else 200
    rows: list[Row] = []
    for n_buses in (1, 2, 3):
        device = Device(n_buses, latency)
        try:
            for cycle in ("stream", "full"):
                rows.append(run_lockstep(device, cycle, max(5, ticks // 2)))
                rows.append(run_driver(device, cycle, ticks))
        finally:
            device.stop()
    write_us, collect_us = hot_costs(100 if args.quick else 400)
    trip, trip_p99 = pty_round_trip(200 if args.quick else 2000)
    print(
        f"LX-224HV, {N_SERVOS} servos at {BAUD} baud, servo latency {args.latency_us:g} µs, "
        f"{ticks} driver ticks per row (reply timeout {REPLY_TIMEOUT_S * 1e3:g} ms; "
        "simulator in its own process); rates in Hz, turnaround and CPU in µs"
    )
    head = (
        f"{'buses':>5} {'cycle':>6} {'loop':>8} {'cycles/s':>8} {'sweeps/s':>8} "
        f"{'ceiling':>7} {'/ceil':>5} {'/lock':>5} {'turn':>5} {'coll':>4} {'missed':>6} "
        f"{'CPU/tick':>8} {'p99':>8}"
    )
    print(head)
    print("-" * len(head))
    lock: dict[tuple[int, str], float] = {}
    for r in rows:
        if r.loop == "lockstep":
            lock[(r.buses, r.cycle)] = r.merit_hz
        turn = "-" if np.isnan(r.turnaround_us) else f"{r.turnaround_us:.0f}"
        print(
            f"{r.buses:>5} {r.cycle:>6} {r.loop:>8} {r.cycles_hz:>8.1f} {r.sweeps_hz:>8.1f} "
            f"{r.ceiling_hz:>7.1f} {r.merit_hz / r.ceiling_hz:>5.0%} "
            f"{r.merit_hz / lock[(r.buses, r.cycle)]:>5.2f} {turn:>5} {r.collisions:>4} "
            f"{r.missed:>6} {r.cpu_median_us:>6.0f}µs {r.cpu_p99_us:>6.0f}µs"
        )
    print(
        f"hot (warm-cache) driver CPU: write() of 18 servos {write_us:.0f} µs, "
        f"collect() of its read's reply {collect_us:.0f} µs"
    )
    wire = 1.0 / ceiling_hz(N_SERVOS, N_SERVOS)
    attainable = 1.0 / (wire + N_SERVOS * (latency + trip))
    full = [r for r in rows if r.buses == 1 and r.cycle == "full"]
    print(
        f"transport: pty round trip median {trip * 1e6:.0f} µs, p99 {trip_p99 * 1e6:.0f} µs; "
        f"1 bus full sweep attainable {attainable:.1f} Hz = {attainable * wire:.0%} of the "
        f"ceiling (zero host time beyond the round trip and the servo latency); reached: "
        + ", ".join(f"{r.loop} {r.sweeps_hz * wire:.0%}" for r in full)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
