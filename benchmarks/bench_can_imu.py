"""Driver cost per control tick: MIT CAN motors and the IMU (issue 4, "Benchmark").

MIT CAN: the quadruped's 12 motors on 4 buses (one per leg, 3 motors each), python-can
``virtual`` buses, the simulated motors of ``sim_stub.mit_motor`` on the other end.

- **burst** is the driver as the loop uses it (docs/design.md §2): per bus ``collect`` (drain and
  route the replies to the previous tick's commands) then ``send`` (one command per motor).
  Timed per tick over all 4 buses, as CPU time of the control thread and as wall time;
  the simulated motors run untimed between ticks (``SimMitMotors.step``).
- **python-can virtual bus alone** moves the same frames with no driver around them
  (the transport's own cost: ``virtual`` deep-copies every frame); its CPU time subtracted
  from the burst's is the driver's own share.
- **lock-step** is the baseline most host libraries use: send one motor its command, wait
  for its reply, next motor. The motors are served from their threads, so the wait
  includes the hand-over to the device side, as it would include the wire on a robot.

The physical floor is the wire: a worst-case 8-byte frame is 135 µs at 1 Mbit/s, so one
leg's burst (3 commands + 3 replies) occupies its bus 810 µs of the 2 ms tick, and a
lock-step round trip is at least 270 µs per motor. Target: burst ≤ 150 µs per tick.

IMU rows come from ``benchmarks/bench_imu.py`` (``imu_rows``), printed in the same run.

    python benchmarks/bench_can_imu.py            # 5000 burst ticks, 500 lock-step ticks
    python benchmarks/bench_can_imu.py --quick    # 300 / 40
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import can
import numpy as np

from drivers.mit_can import MitCanDriver, MotorJoint, frame_bits
from drivers.mit_can.codec import ReplyDecoder
from sim_stub.mit_motor import SimMitMotors, SimMotorSpec

TICK_HZ = 500.0
TARGET_US = 150.0
LEGS = 4
_BENCH_DIR = Path(__file__).resolve().parent


class Buses:
    """4 legs: host bus + driver, device bus + simulated motors, per leg."""

    def __init__(self) -> None:
        self.host: list[can.BusABC] = []
        self.device: list[can.BusABC] = []
        self.drivers: list[MitCanDriver] = []
        self.sims: list[SimMitMotors] = []
        for leg in range(LEGS):
            channel = f"bench-can-imu-{leg}"
            host = can.Bus(interface="virtual", channel=channel)
            device = can.Bus(interface="virtual", channel=channel)
            joints = [
                MotorJoint(1, f"leg{leg}_abad", -0.5, 0.5, kp=40.0, kd=1.0),
                MotorJoint(2, f"leg{leg}_thigh", -1.0, 3.5, kp=40.0, kd=1.0),
                MotorJoint(3, f"leg{leg}_knee", -2.6, -0.6, kp=40.0, kd=1.0, zero_offset=-2.6),
            ]
            specs = [SimMotorSpec(1), SimMotorSpec(2, position=1.2), SimMotorSpec(3, position=0.6)]
            self.host.append(host)
            self.device.append(device)
            self.drivers.append(MitCanDriver(host, joints, name=f"leg{leg}"))
            self.sims.append(SimMitMotors(device, specs))

    def serve(self, on: bool) -> None:
        for sim in self.sims:
            sim.start() if on else sim.close()

    def close(self) -> None:
        self.serve(False)
        for bus in self.host + self.device:
            bus.shutdown()


def _targets(k: int) -> np.ndarray:
    """A trot-like swing of thigh and knee (joint radians) at tick ``k``."""
    phase = 2 * math.pi * 2.0 * k / TICK_HZ
    return np.array([0.0, 1.2 + 0.3 * math.sin(phase), -2.0 + 0.3 * math.cos(phase)])


def burst(buses: Buses, ticks: int) -> tuple[list[int], list[int]]:
    """Per tick: CPU ns and wall ns of collect + send over all buses."""
    cpu, wall = [], []
    zeros = np.zeros(3)
    for k in range(ticks):
        now = k / TICK_HZ
        q = _targets(k)
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        for driver in buses.drivers:
            driver.collect(now)
            driver.send(q, zeros, now)
        w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
        for sim in buses.sims:
            sim.step(now)
    missed = sum(m.missed for d in buses.drivers for m in d.health.motors)
    if missed:
        raise RuntimeError(f"burst benchmark lost {missed} replies; the numbers would lie")
    return cpu, wall


def transport_floor(buses: Buses, ticks: int) -> list[int]:
    """Per tick: CPU ns of python-can alone moving the burst's frames (12 sends, then
    12 replies and one empty poll per bus received), so the driver's share can be read off.
    """
    command = can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False)
    reply = can.Message(arbitration_id=0, data=bytes(8), is_extended_id=False)
    cpu = []
    for _ in range(ticks):
        c0 = time.thread_time_ns()
        for host in buses.host:
            for _ in range(3):
                host.send(command, timeout=0)
        c1 = time.thread_time_ns()
        for device in buses.device:  # untimed: the motors' side
            while device.recv(timeout=0) is not None:
                pass
            for _ in range(3):
                device.send(reply, timeout=0)
        c2 = time.thread_time_ns()
        for host in buses.host:
            while host.recv(timeout=0) is not None:
                pass
        cpu.append(c1 - c0 + time.thread_time_ns() - c2)
    return cpu


def lock_step(buses: Buses, ticks: int) -> tuple[list[int], list[int]]:
    """Per tick: CPU ns and wall ns of 12 × (send one command, wait for its reply)."""
    cpu, wall = [], []
    decoders = [[ReplyDecoder(j).decode for j in driver.joints] for driver in buses.drivers]
    for k in range(ticks):
        q = _targets(k)
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        for driver, host, decode in zip(buses.drivers, buses.host, decoders, strict=True):
            for i, joint in enumerate(driver.joints):
                frame = driver.command_frame(
                    i, position=float(q[i]), velocity=0.0, kp=joint.kp, kd=joint.kd, torque=0.0
                )
                host.send(
                    can.Message(arbitration_id=joint.can_id, data=frame, is_extended_id=False),
                    timeout=0,
                )
                while (msg := host.recv(timeout=0.1)) is not None and msg.data[0] != joint.can_id:
                    pass
                if msg is None:
                    raise RuntimeError(f"lock-step: no reply from {joint.name}")
                decode[i](msg.data)
        w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
    return cpu, wall


def _us(samples_ns: list[int]) -> tuple[float, float]:
    us = np.asarray(samples_ns, dtype=np.float64) / 1e3
    return float(np.median(us)), float(np.percentile(us, 99))


def can_rows(quick: bool) -> list[tuple[str, float, float, str]]:
    """``(name, median µs, p99 µs, comparison)`` for the MIT CAN cases."""
    buses = Buses()
    try:
        buses.serve(True)
        for driver in buses.drivers:
            driver.enable(timeout=1.0, ramp=0.02)
        buses.serve(False)
        b_cpu, b_wall = burst(buses, 300 if quick else 5000)
        floor = transport_floor(buses, 300 if quick else 5000)
        buses.serve(True)
        l_cpu, l_wall = lock_step(buses, 40 if quick else 500)
        for driver in buses.drivers:
            driver.disable(timeout=1.0)
    finally:
        buses.close()
    (bc_med, bc_p99), (bw_med, bw_p99) = _us(b_cpu), _us(b_wall)
    (lw_med, lw_p99), (lc_med, lc_p99) = _us(l_wall), _us(l_cpu)
    f_med, f_p99 = _us(floor)
    wire_bus = 3 * 2 * frame_bits(8) * 1.0  # [µs] at 1 Mbit/s: 3 commands + 3 replies
    wire_lock = 4 * wire_bus
    tick_us = 1e6 / TICK_HZ
    rows = [
        ("burst, CPU (collect + send)", bc_med, bc_p99, f"{bc_med / TARGET_US:.2f}× target"),
        ("burst, wall", bw_med, bw_p99, f"{bw_med / TARGET_US:.2f}× target"),
        ("  python-can virtual bus alone, CPU", f_med, f_p99, f"{f_med / bc_med:.0%} of burst"),
        (
            "  driver's own share, CPU",
            bc_med - f_med,
            math.nan,
            f"{(bc_med - f_med) / TARGET_US:.2f}× target",
        ),
        ("lock-step baseline, wall", lw_med, lw_p99, f"{lw_med / bw_med:.1f}× burst"),
        ("lock-step baseline, CPU", lc_med, lc_p99, f"{lc_med / bc_med:.1f}× burst"),
        (
            "wire: one leg's burst, worst case",
            wire_bus,
            wire_bus,
            f"{wire_bus / tick_us:.1%} of tick",
        ),
        (
            "wire: lock-step 12 motors, floor",
            wire_lock,
            wire_lock,
            f"{wire_lock / tick_us:.0%} of tick",
        ),
    ]
    return rows


def _imu_rows(quick: bool) -> tuple[list[tuple[str, float, float]], Callable[..., str] | None]:
    sys.path.insert(0, str(_BENCH_DIR))
    try:
        import bench_imu  # noqa: PLC0415 (optional sibling benchmark, owned by the IMU driver)
    except ImportError:
        return [], None
    return bench_imu.imu_rows(quick), bench_imu.table


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short run (seconds), for CI")
    args = parser.parse_args()
    rows = can_rows(args.quick)
    print(
        f"MIT CAN, 12 motors on 4 buses, per {1e3 / TICK_HZ:g} ms tick (target burst ≤ "
        f"{TARGET_US:g} µs)"
    )
    print(f"{'case':<36} {'median µs':>10} {'p99 µs':>8}  comparison")
    for name, median, p99, comparison in rows:
        p99_text = "—" if math.isnan(p99) else f"{p99:.1f}"
        print(f"{name:<36} {median:>10.1f} {p99_text:>8}  {comparison}")
    imu, table = _imu_rows(args.quick)
    print()
    if table is None:
        print("IMU: benchmarks/bench_imu.py not found, no IMU rows")
    else:
        print(table(imu))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
