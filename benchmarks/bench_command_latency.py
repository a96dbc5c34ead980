"""Command latency: from an operator sending a command to the first frame that carries it.

The service (quadruped on simulated CAN, 250 Hz, Zenoh link on loopback) runs in this
process; an operator in a second process sends ``speed`` commands, alternating values, and
prints when it sent each. The service notes, for the tick that applied each command, when
that tick's CAN burst had been written. Both use CLOCK_MONOTONIC, which all processes
share. The difference is the latency to the first CAN frame reflecting the command
(issue 6; target p99 ≤ one tick + 2 ms). A second table gives the operator's round trip
to the ACK.

    python benchmarks/bench_command_latency.py            # 300 commands
    python benchmarks/bench_command_latency.py --quick    # 30 commands
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import logging
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.hardware import Hardware
from firmware_host.link.config import LinkOverrides
from firmware_host.runner import open_links, run_service
from firmware_host.service import Service
from firmware_host.simulation import SimulatedRobot

OPERATOR = r"""
import json, sys, time
from firmware_host.link.config import OperatorConfig
from firmware_host.link.operator import OperatorLink
endpoint, count, period = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
with OperatorLink.open(OperatorConfig.from_cli([endpoint], None)) as op:
    for i in range(count):
        sent = time.monotonic()
        reply = op.command("quadruped", "speed", {"speed": 0.9 if i % 2 else 1.0}, timeout=5.0)
        acked = time.monotonic()
        print(json.dumps({"sent": sent, "acked": acked, "tick": reply.body.get("tick")}),
              flush=True)
        time.sleep(period)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="30 commands instead of 300")
    args = parser.parse_args(argv)
    count = 30 if args.quick else 300
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
    rate = 250.0
    description = replace(load_description(shipped_description_path("quadruped")), rate_hz=rate)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    written: dict[int, float] = {}  # tick → when its burst had been written
    original_write = Hardware.write

    def timed_write(self: Hardware, position: np.ndarray, velocity: np.ndarray, now: float) -> None:
        original_write(self, position, velocity, now)
        written[service_tick[0]] = time.monotonic()

    service_tick = [0]
    operator: subprocess.Popen[str] | None = None

    def script(service: Service) -> None:
        nonlocal operator
        service_tick[0] = service.tick
        if service.mode.value == "stand" and operator is None:
            service.command("walk", {})
            operator = subprocess.Popen(
                [sys.executable, "-c", OPERATOR, endpoint, str(count), "0.05"],
                stdout=subprocess.PIPE,
                text=True,
            )
        if operator is not None and operator.poll() is not None:
            service.request_shutdown()

    Hardware.write = timed_write  # type: ignore[method-assign]
    links = open_links(
        description, network=True, overrides=LinkOverrides(listen=(endpoint,)), echo_log=False
    )
    try:
        with SimulatedRobot(description) as sim:
            summary = run_service(
                sim.description, links, duration=count * 0.1 + 60, script=script
            )
    finally:
        links.close()
        Hardware.write = original_write  # type: ignore[method-assign]
    assert operator is not None and operator.stdout is not None
    rows = [json.loads(line) for line in operator.stdout.read().splitlines()]
    latency = np.array([written[r["tick"]] - r["sent"] for r in rows if r["tick"] in written])
    round_trip = np.array([r["acked"] - r["sent"] for r in rows])
    if not len(latency) or not len(round_trip):
        print(
            f"no command measured: {len(rows)} acknowledged, {len(latency)} matched to a "
            f"burst; the service ended in {summary.final_mode}, faults: "
            f"{'; '.join(summary.faults) or 'none'}",
            file=sys.stderr,
        )
        return 1
    tick_ms = 1e3 / rate
    print(
        f"command latency, quadruped sim at {rate:g} Hz, {len(latency)} commands "
        f"(target p99 ≤ one tick + 2 ms = {tick_ms + 2:.1f} ms)"
    )
    print(f"{'measure':<38}{'median ms':>10}{'p99 ms':>9}{'max ms':>9}{'p99/target':>12}")
    for name, values in (
        ("send → first CAN burst with it", latency),
        ("send → ACK at the operator", round_trip),
    ):
        ms = values * 1e3
        print(
            f"{name:<38}{np.median(ms):10.2f}{np.percentile(ms, 99):9.2f}{ms.max():9.2f}"
            f"{np.percentile(ms, 99) / (tick_ms + 2):12.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
