"""Recording cost (issue 7, "Benchmark"), for a hexapod-sized record (18 joints, 6 legs)
and a quadruped-sized one (12 joints, 4 legs), the shipped robot descriptions.

- **rec.tick**: what one ``Recorder.tick`` costs the control loop (wall time of the call,
  the recorder process running beside it), paced at 250 and 500 Hz as the loop calls
  it, and back to back (warm caches). Budget: 20 µs per tick (issue 7 target).
- **recorder throughput**: ticks per second the recorder process's work sustains (binary
  record → JSON ``/tick`` and ``/tf`` → ZSTD chunks → file, fsync included), measured
  in this process on pre-packed frames; the last column is its headroom over 500 Hz.
- **bytes per hour**: file bytes per tick of the paced runs (their chunks close on time,
  every 25 ms, as on the robot; schemas, metadata and the description attachment
  excluded), times the ticks of an hour at that rate.

Loop lateness with and without recording at 250 and 500 Hz needs the service loop and
is measured by ``benchmarks/bench_service.py``, not here.

    python benchmarks/bench_recording.py            # 10 s paced per rate, 20000 throughput
    python benchmarks/bench_recording.py --quick    # 0.3 s / 1000

For a combined benchmark, ``tick_cost_rows(quick)`` returns ``(name, median µs, p99 µs)``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.recorder_process import FrameWriter
from firmware_host.recording.records import FRAME, Kind, RecordLayout, TickCodec, json_frame
from firmware_host.recording.sink import McapSink, SinkConfig

BUDGET_US = 20.0
ROBOTS = {"hexapod": "tripod", "quadruped": "trot"}


def _layout(robot: str) -> tuple[RecordLayout, str]:
    path = shipped_description_path(robot)
    d = load_description(path)
    layout = RecordLayout(d.robot_id, tuple(j.name for j in d.joints),
                          tuple(leg.name for leg in d.legs))
    return layout, path.read_text(encoding="utf-8")


def _ticks(layout: RecordLayout, gait: str, n: int, rate: float) -> list[dict[str, Any]]:
    """Pre-computed tick arguments of a robot walking (so that only the call is timed)."""
    legs, joints = len(layout.leg_names), len(layout.joint_names)
    offsets = np.linspace(0, math.pi, legs, endpoint=False)
    leg_of = np.arange(joints) * legs // joints
    out = []
    for k in range(n):
        t = k / rate
        phase = np.mod(2 * math.pi * 1.5 * t + offsets, 2 * math.pi)
        target = 0.3 * np.sin(phase[leg_of]) + 0.01 * np.arange(joints)
        out.append({
            "tick": k, "t": t, "dt": 1 / rate, "lateness_us": 60.0 + 20 * math.sin(k),
            "mode": "walk", "gait": gait, "target": target, "measured": target - 1e-3,
            "phase": phase, "amplitude": np.ones(legs), "offset": np.zeros(legs),
            "feed": 0.01 * np.sin(phase), "support": np.cos(phase) > 0, "duty": 0.75,
            "attitude": (0.02 * math.sin(t), 0.01 * math.cos(t), 0.1 * t), "stale": False,
            "command": {"gait": gait, "speed": 0.5, "heading": 0.0},
        })
    return out


def _tick_cost(rec: Recorder, ticks: list[dict[str, Any]], rate: float | None) -> list[int]:
    samples = []
    begin = time.monotonic()
    for i, values in enumerate(ticks):
        args = dict(values)
        tick, t = args.pop("tick"), args.pop("t")
        started = time.perf_counter_ns()
        rec.tick(tick, t, **args)
        samples.append(time.perf_counter_ns() - started)
        if rate is not None:
            delay = begin + (i + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    return samples


def _us(samples: list[int]) -> tuple[float, float]:
    return float(np.median(samples)) / 1e3, float(np.percentile(samples, 99)) / 1e3


def paced_rows(quick: bool) -> list[tuple[str, float, float, float, float]]:
    """``(robot, rate Hz, median µs, p99 µs, file bytes per tick)`` of ``rec.tick`` paced
    at 250 and 500 Hz into a real recording (its chunks close on time, as on the robot)."""
    seconds = 0.3 if quick else 10.0
    rows = []
    for robot, gait in ROBOTS.items():
        layout, toml = _layout(robot)
        for rate in (250.0, 500.0):
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "bench.mcap"
                rec = Recorder.start(path, layout, toml, "bench")
                header = path.stat().st_size
                try:
                    cost = _tick_cost(rec, _ticks(layout, gait, int(seconds * rate), rate), rate)
                finally:
                    summary = rec.close()
                size = path.stat().st_size
            if summary.dropped or summary.error:
                raise RuntimeError(f"{robot}: {summary}")
            rows.append((robot, rate, *_us(cost), (size - header) / len(cost)))
    return rows


def burst_rows() -> list[tuple[str, float, float]]:
    """``(name, median µs, p99 µs)`` of 1000 ``rec.tick`` calls back to back per robot."""
    rows = []
    for robot, gait in ROBOTS.items():
        layout, toml = _layout(robot)
        with tempfile.TemporaryDirectory() as tmp:
            rec = Recorder.start(Path(tmp) / "bench.mcap", layout, toml, "bench")
            try:
                burst = _tick_cost(rec, _ticks(layout, gait, 1000, 500.0), None)
            finally:
                rec.close()
        rows.append((f"{robot} rec.tick, back to back", *_us(burst)))
    return rows


def tick_cost_rows(quick: bool) -> list[tuple[str, float, float]]:
    """``(name, median µs, p99 µs)`` of ``rec.tick``: paced rows, then back to back."""
    return [(f"{robot} rec.tick, paced {rate:.0f} Hz", median, p99)
            for robot, rate, median, p99, _size in paced_rows(quick)] + burst_rows()


def throughput_rows(quick: bool) -> list[tuple[str, float]]:
    """``(robot, ticks/s)`` the recorder's work sustains, on pre-packed frames."""
    n = 1000 if quick else 20000
    rows = []
    for robot, gait in ROBOTS.items():
        layout, toml = _layout(robot)
        codec = TickCodec(layout)
        frames = []
        for v in _ticks(layout, gait, n, 500.0):
            frames.append(codec.pack(v["tick"], v["t"], v["dt"], v["lateness_us"], 0,
                                     v["attitude"], v["stale"], v["target"], v["measured"],
                                     v["phase"], v["amplitude"], v["offset"], v["feed"],
                                     v["support"], v["duty"])[FRAME.size:])
        state = json_frame(Kind.STATE, {"mode": "walk", "gait": gait,
                                        "command": {"gait": gait, "speed": 0.5}})
        with tempfile.TemporaryDirectory() as tmp:
            config = SinkConfig(target=str(Path(tmp) / "x.mcap"), layout=layout,
                                description_toml=toml, software_version="bench",
                                start_ns=time.time_ns(), rotate_bytes=1 << 40,
                                rotate_seconds=1e9, chunk_size=64 << 10)
            sink = McapSink(config)
            writer = FrameWriter(sink, config)
            writer.frame(Kind.STATE, state[FRAME.size:])
            started = time.perf_counter()
            for i, payload in enumerate(frames):
                writer.frame(Kind.TICK, payload)
                if i % 5 == 4:  # the recorder's batches: 10 ms of ticks at 500 Hz
                    sink.service()
            sink.close()
            rows.append((robot, n / (time.perf_counter() - started)))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short run (for the test)")
    args = parser.parse_args()
    paced = paced_rows(args.quick)
    print(f"Loop-side cost of recording per tick (budget {BUDGET_US:.0f} µs)")
    print(f"{'case':<38} {'median µs':>10} {'p99 µs':>8} {'median/budget':>14} "
          f"{'p99/budget':>11}")
    cases = [(f"{robot} rec.tick, paced {rate:.0f} Hz", median, p99)
             for robot, rate, median, p99, _size in paced] + burst_rows()
    for name, median, p99 in cases:
        print(f"{name:<38} {median:>10.1f} {p99:>8.1f} {median / BUDGET_US:>13.2f}x "
              f"{p99 / BUDGET_US:>10.2f}x")
    print()
    print("Recorder process (JSON, ZSTD chunks, file) and what the files weigh")
    print(f"{'robot':<10} {'ticks/s':>9} {'x 500 Hz':>9} {'rate Hz':>8} {'B/tick':>7} "
          f"{'MB/hour':>8}")
    throughput = dict(throughput_rows(args.quick))
    for robot, rate, _median, _p99, per_tick in paced:
        print(f"{robot:<10} {throughput[robot]:>9.0f} {throughput[robot] / 500:>9.1f} "
              f"{rate:>8.0f} {per_tick:>7.0f} {per_tick * rate * 3600 / 1e6:>8.0f}")
    print()
    print("Loop lateness with and without recording (250/500 Hz): benchmarks/bench_service.py")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
