"""IMU cost per control tick (issue 4, "Benchmark": IMU parse time per tick).

The service ticks at 500 Hz (2 ms) and collects the IMU once per tick. Bytes arrive at
the sensor's average stream rate, cut into per-tick chunks (fractions carry over):

- WitMotion at 200 Hz with the factory content (4 frames, 44 B per sample): 8800 B/s,
  17.6 B per tick;
- BNO08x UART-RVC at its fixed 100 Hz (19 B per frame): 1900 B/s, 3.8 B per tick.

Rows per protocol: ``parse`` times the pure work of a poll after the read (``rest +
chunk`` through the protocol parser, then the latest attitude through the mounting
rotation); ``poll (pty)`` times the whole :meth:`ImuReader.poll` on a real pty, the
kernel read included, with the benchmark writing each tick's chunk as the device. The
last column is p99 as a share of the 2 ms tick, the budget everything else shares.

    python benchmarks/bench_imu.py            # 20000 ticks per row
    python benchmarks/bench_imu.py --quick    # 2000 ticks per row

For the combined benchmark, ``imu_rows(quick)`` returns ``(name, median µs, p99 µs)``.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import time
import tty
from collections.abc import Callable, Iterator

import numpy as np

from drivers.imu import ImuReader
from drivers.imu import bno08x_rvc as rvc
from drivers.imu import witmotion as wit
from drivers.imu.mounting import Mounting

TICK_HZ = 500.0
STREAMS = {  # protocol: (samples per second, bytes per sample)
    "witmotion": (200.0, 4 * wit.FRAME_LENGTH),
    "bno08x-rvc": (100.0, rvc.FRAME_LENGTH),
}
MOUNTING = (math.pi, 0.0, math.pi / 2)  # a non-trivial mounting: flipped and turned


def _sample(protocol: str, k: int) -> bytes:
    """Wire bytes of sample ``k`` of a gently rocking body."""
    t = k / STREAMS[protocol][0]
    roll, pitch, yaw = 0.1 * math.sin(t), 0.05 * math.cos(2 * t), math.remainder(0.2 * t, math.tau)
    if protocol == "bno08x-rvc":
        return rvc.encode(rvc.RvcFrame(k % 256, yaw, pitch, roll, 0.1, -0.2, 9.8))
    return (
        wit.encode(wit.Acceleration(0.1, -0.2, 9.8, 25.0))
        + wit.encode(wit.AngularVelocity(0.01, -0.02, 0.2, 25.0))
        + wit.encode(wit.Angle(roll, pitch, yaw, 0x3F9))
        + wit.frame(wit.MAGNETIC, (220, 0, -420, 2500))
    )


def _chunks(protocol: str, ticks: int) -> Iterator[bytes]:
    """Per-tick chunks of the protocol's stream at its average byte rate."""
    rate, size = STREAMS[protocol]
    per_tick = rate * size / TICK_HZ
    stream = b"".join(_sample(protocol, k) for k in range(math.ceil(ticks * per_tick / size) + 1))
    for tick in range(ticks):
        yield stream[math.floor(tick * per_tick) : math.floor((tick + 1) * per_tick)]


def _stats(samples_ns: list[int]) -> tuple[float, float]:
    us = np.array(samples_ns, dtype=np.float64) / 1e3
    return float(np.median(us)), float(np.percentile(us, 99))


def _time_parse(protocol: str, ticks: int) -> tuple[float, float]:
    codec = {"witmotion": wit, "bno08x-rvc": rvc}[protocol]
    attitude: Callable[[object], tuple[float, float, float] | None] = codec.attitude
    mounting = Mounting(MOUNTING)
    rest = b""
    times: list[int] = []
    clock = time.perf_counter_ns
    for chunk in _chunks(protocol, ticks):
        start = clock()
        frames, rest, _ = codec.parse(rest + chunk)
        for frame in reversed(frames):
            sensor = attitude(frame)
            if sensor is not None:
                mounting.body_attitude(*sensor)
                break
        times.append(clock() - start)
    return _stats(times)


def _time_poll(protocol: str, ticks: int) -> tuple[float, float]:
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        with ImuReader(os.ttyname(slave), protocol=protocol, mounting=MOUNTING) as reader:
            times: list[int] = []
            clock = time.perf_counter_ns
            for chunk in _chunks(protocol, ticks):
                if chunk:
                    os.write(master, chunk)
                    # Untimed: wait until the kernel has the chunk ready for the reader.
                    select.select([slave], [], [], 0.05)
                start = clock()
                reader.poll(time.monotonic())
                times.append(clock() - start)
            if reader.counters.checksum_errors or reader.attitude is None:
                raise RuntimeError(f"benchmark stream was not parsed cleanly: {reader.counters}")
    finally:
        os.close(master)
        os.close(slave)
    return _stats(times)


def imu_rows(quick: bool) -> list[tuple[str, float, float]]:
    """``(name, median µs, p99 µs)`` per protocol and measurement (module docstring)."""
    ticks = 2000 if quick else 20000
    rows = []
    for protocol, (rate, size) in STREAMS.items():
        per_tick = rate * size / TICK_HZ
        rows.append((f"{protocol} parse, {per_tick:.1f} B/tick", *_time_parse(protocol, ticks)))
        rows.append((f"{protocol} poll (pty), {per_tick:.1f} B/tick", *_time_poll(protocol, ticks)))
    return rows


def table(rows: list[tuple[str, float, float]]) -> str:
    period_us = 1e6 / TICK_HZ
    lines = [f"{'IMU per tick at 500 Hz':<36} {'median µs':>10} {'p99 µs':>8} {'p99/tick':>9}"]
    for name, median, p99 in rows:
        lines.append(f"{name:<36} {median:>10.1f} {p99:>8.1f} {p99 / period_us:>8.2%}")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2000 ticks per row instead of 20000")
    args = parser.parse_args()
    print(table(imu_rows(args.quick)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
