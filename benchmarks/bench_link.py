"""The Zenoh link on loopback: command round trip and telemetry cost per tick (issue 6).

A robot process runs :class:`RobotLink` in a 250 Hz deadline loop
(:class:`firmware_host.clock.DeadlineClock`) the way the service does (docs/design.md §2): poll
commands and ACK them (stage 2), then publish (stage 6) joints / imu / cpg / loop at their
default rates (25 / 25 / 25 / 5 Hz) with payloads the size of the hexapod's (18 joints,
6 legs, built from numpy arrays as the service holds them) and ``status`` every tick. This
process is the operator: it subscribes to everything and sends commands.

- **cmd round trip**: ``OperatorLink.command`` until the ACK is back, one at a time with a
  random gap so arrivals fall uniformly across the tick. At 250 Hz a command waits up to
  one tick for stage 2 to poll it; the 2 kHz row shows the link alone. Target (issue 6):
  p99 ≤ one tick + 2 ms. The full figure "gaitd cmd → first servo packet" needs the
  service and is the service benchmark's (not measured here).
- **publish stage**: time of stage 6 per tick (building the payloads from the tick's
  arrays, encoding, putting), with all telemetry on vs. telemetry off (status only), as
  CPU time of the loop thread (its own cost) and as wall time (what the loop waits,
  preemption by other processes included). Target: telemetry adds ≤ 30 µs per tick
  (CPU mean on − mean off).
- **loop lateness** (wake − deadline) in the same runs, telemetry on vs. off.

    python benchmarks/bench_link.py           # 400 commands per rate, 8 s publish runs
    python benchmarks/bench_link.py --quick   # 20 commands, 1 s runs
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import random
import socket
import time
from collections.abc import Sequence
from multiprocessing.synchronize import Event
from typing import Any

import numpy as np

from firmware_host.clock import DeadlineClock
from firmware_host.link import (
    STREAMS,
    CommandSpec,
    LinkConfig,
    OperatorConfig,
    OperatorLink,
    RobotLink,
)

LOOP_HZ = 250.0
LEGS = ("FL", "ML", "RL", "FR", "MR", "RR")
JOINTS = [f"{leg}_{j}" for leg in LEGS for j in ("yaw", "knee", "ankle")]
TELEMETRY_TARGET_US = 30.0
ONES, ZEROS = np.ones(6), np.zeros(6)


def free_endpoint() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


class Tick:
    """What the service holds after stage 5, as numpy arrays (not timed)."""

    def __init__(self, index: int, now: float) -> None:
        self.index, self.now = index, now
        self.phase = (np.arange(6) + now * 2 * np.pi) % (2 * np.pi)
        self.target = np.sin(self.phase).repeat(3) * 0.3
        self.measured = self.target + 0.001
        self.support = np.sin(self.phase) > 0


def publish_stage(link: RobotLink, tick: Tick, state: dict[str, Any],
                  lateness_us: np.ndarray) -> None:
    """Stage 6 as the service does it: build each due payload, publish, then status."""
    k, now = tick.index, tick.now
    if link.due("joints", now):
        link.publish("joints", {"tick": k, "t": now, "joints": {
            "name": JOINTS, "target": tick.target, "measured": tick.measured}}, now)
    if link.due("imu", now):
        link.publish("imu", {"tick": k, "t": now, "attitude": {
            "roll": 0.01, "pitch": -0.02, "yaw": 0.3, "stale": False}}, now)
    if link.due("cpg", now):
        link.publish("cpg", {"tick": k, "t": now, "legs": {
            "name": LEGS, "phase": tick.phase, "amplitude": ONES, "offset": ZEROS,
            "feed": ZEROS, "support": tick.support}}, now)
    if link.due("loop", now):
        link.publish("loop", {"tick": k, "t": now, "rate_hz": LOOP_HZ, "lateness_us": {
            "p50": float(np.median(lateness_us)), "max": float(lateness_us.max())},
            "overruns": 0}, now)
    link.status(state, now)


def robot(endpoint: str, rate_hz: float, telemetry: bool, stop: Event, out: Any) -> None:
    """The robot process: a deadline loop over the real link until ``stop`` is set."""
    table = {"listen": [endpoint], "command_rate": 10_000.0, "command_burst": 1000,
             "telemetry": {} if telemetry else dict.fromkeys(STREAMS, 0)}
    link = RobotLink.open(LinkConfig.from_description(table, "bench"),
                          CommandSpec(gaits=("tripod",)))
    clock = DeadlineClock(1.0 / rate_hz)
    state: dict[str, Any] = {"mode": "walk", "gait": "tripod", "faults": [],
                             "command": {"speed": 1.0, "amplitude": 1.0, "heading": 0.0}}
    lateness: list[float] = []
    publish: list[float] = []
    publish_cpu: list[float] = []
    recent = np.zeros(64)
    try:
        while not stop.is_set():
            timing = clock.wait()
            now = timing.wake_ns / 1e9
            lateness.append(timing.lateness_ns / 1e3)
            recent[timing.index % 64] = lateness[-1]
            for command in link.poll(4):
                state["command"] = {**state["command"], **command.args}
                command.accept(timing.index, state)
            tick = Tick(timing.index, now)
            start, cpu = time.perf_counter_ns(), time.thread_time_ns()
            publish_stage(link, tick, state, recent)
            publish_cpu.append((time.thread_time_ns() - cpu) / 1e3)
            publish.append((time.perf_counter_ns() - start) / 1e3)
    finally:
        link.close()
        out.put({"lateness_us": lateness[1:], "publish_us": publish[1:],
                 "publish_cpu_us": publish_cpu[1:]})


class Robot:
    """A robot process and an operator session subscribed to everything it sends."""

    def __init__(self, rate_hz: float, telemetry: bool) -> None:
        ctx = mp.get_context("spawn")
        self.endpoint = free_endpoint()
        self.stop, self.out = ctx.Event(), ctx.Queue()
        self.process = ctx.Process(target=robot, daemon=True,
                                   args=(self.endpoint, rate_hz, telemetry, self.stop, self.out))
        self.process.start()
        deadline = time.monotonic() + 30
        while True:
            try:
                self.op = OperatorLink.open(OperatorConfig.from_cli([self.endpoint], None))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.feed = self.op.feed("bench", STREAMS)

    def finish(self) -> dict[str, list[float]]:
        self.feed.close()
        self.op.close()
        self.stop.set()
        result: dict[str, list[float]] = self.out.get(timeout=30)
        self.process.join(timeout=30)
        return result


def round_trips(rate_hz: float, count: int) -> list[float]:
    """Command round trips (ms) through the link to a robot looping at ``rate_hz``."""
    rig = Robot(rate_hz, telemetry=True)
    try:
        while not rig.op.alive(timeout=1.0):
            time.sleep(0.1)
        times = []
        for i in range(count + 5):
            time.sleep(random.uniform(0.0, 2.0 / rate_hz))
            start = time.perf_counter()
            reply = rig.op.command("bench", "speed", {"speed": 0.1 + (i % 10) / 10}, timeout=2.0)
            elapsed = time.perf_counter() - start
            rig.feed.poll()
            if not reply.ok:
                raise RuntimeError(f"benchmark command refused: {reply.error}")
            times.append(elapsed * 1e3)
        return times[5:]  # the first few include session warm-up
    finally:
        rig.finish()


def tick_costs(seconds: float, telemetry: bool) -> dict[str, list[float]]:
    rig = Robot(LOOP_HZ, telemetry)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rig.feed.poll()
        time.sleep(0.05)
    return rig.finish()


def pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 commands, 1 s runs (tests)")
    args = parser.parse_args(argv)
    count, seconds = (20, 1.0) if args.quick else (400, 8.0)

    rows: list[tuple[str, str, float, float, float, float | None, float | None]] = []
    for rate in (LOOP_HZ, 2000.0):
        rtt = round_trips(rate, count)
        rtt_target = 1e3 / LOOP_HZ + 2.0
        rows.append((f"cmd round trip, loop {rate:g} Hz", "ms", pct(rtt, 50), pct(rtt, 99),
                     float(np.mean(rtt)), rtt_target, pct(rtt, 99) / rtt_target))
    runs = {on: tick_costs(seconds, on) for on in (True, False)}
    added = float(np.mean(runs[True]["publish_cpu_us"]) - np.mean(runs[False]["publish_cpu_us"]))
    for key, what in (("publish_cpu_us", "CPU"), ("publish_us", "wall")):
        for on in (True, False):
            cost = runs[on][key]
            rows.append((f"publish stage {what}, telemetry {'on' if on else 'off'}", "µs",
                         pct(cost, 50), pct(cost, 99), float(np.mean(cost)), None, None))
    for on in (True, False):
        late = runs[on]["lateness_us"]
        rows.append((f"loop lateness, telemetry {'on' if on else 'off'}", "µs", pct(late, 50),
                     pct(late, 99), float(np.mean(late)), None, None))
    rows.append(("telemetry added per tick (CPU mean)", "µs", added, float("nan"), added,
                 TELEMETRY_TARGET_US, added / TELEMETRY_TARGET_US))

    print(f"{'link on loopback (robot loop ' + format(LOOP_HZ, 'g') + ' Hz)':<38} {'unit':>4} "
          f"{'median':>8} {'p99':>8} {'mean':>8} {'target':>8} {'ratio':>6}")
    for name, unit, median, p99, mean, target, ratio in rows:
        tail = f"{'':>8} {'':>6}"
        if target is not None and ratio is not None:
            tail = f"{target:>8.1f} {ratio:>6.2f}"
        print(f"{name:<38} {unit:>4} {median:>8.1f} {p99:>8.1f} {mean:>8.1f} {tail}")
    print(f"({count} commands per rate; publish runs {seconds:g} s, "
          f"{len(runs[True]['publish_us'])} ticks with telemetry on; ratio = p99 or "
          "added mean / target)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
