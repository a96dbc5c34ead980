"""A flood of 1000 commands/s for 5 s: every query is answered or explicitly refused, the
rate limit holds, an e-stop still gets through and the loop keeps its period (issue 6).

The flood comes from a separate interpreter so the loop's lateness measures the link's
cost, not the sender's share of this process's GIL.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from linkrig import RATE_HZ, TestRobot

from firmware_host.link import OperatorLink

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

FLOOD_HZ = 1000
FLOOD_S = 5.0
RATE, BURST = 50, 20


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def test_flood_is_answered_rate_limited_and_does_not_starve_the_loop(
    robots: Callable[..., TestRobot], operators: Callable[..., OperatorLink]
) -> None:
    robot = robots("hexapod", table={"command_rate": RATE, "command_burst": BURST})
    operator = operators(robot.endpoint)
    time.sleep(0.5)
    quiet = len(robot.lateness_s)
    sender = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("flood_sender.py")), robot.endpoint,
         "hexapod", str(FLOOD_HZ), str(FLOOD_S)],
        stdout=subprocess.PIPE, text=True,
    )
    time.sleep(FLOOD_S / 2)
    estop = operator.command("hexapod", "estop", {}, timeout=5)  # mid-flood, bucket empty
    out, _ = sender.communicate(timeout=60)
    during = robot.lateness_s[quiet:]
    summary = json.loads(out)
    print(f"\nflood: {summary}\nloop lateness during the flood: p50 "
          f"{percentile(during, 0.5) * 1e3:.2f} ms, p99 {percentile(during, 0.99) * 1e3:.2f} ms,"
          f" max {max(during) * 1e3:.2f} ms over {len(during)} ticks (quiet p99 "
          f"{percentile(robot.lateness_s[:quiet], 0.99) * 1e3:.2f} ms)")

    assert sender.returncode == 0
    assert summary["sent"] == FLOOD_HZ * FLOOD_S
    assert summary["not_one_reply"] == 0
    assert estop.ok and estop.body["state"]["mode"] == "estop"  # never rate-limited
    refusals = summary["errors"]
    limited = (f"rate limit: more than {RATE} commands/s (bursts of {BURST}); "
               "not applied, retry later")
    in_estop = "in estop: 'speed' is not allowed; send 'clear' first"
    assert set(refusals) <= {limited, in_estop}
    assert summary["acks"] + sum(refusals.values()) == summary["sent"]
    admitted = summary["acks"] + refusals.get(in_estop, 0)
    assert admitted <= BURST + RATE * summary["elapsed_s"] + 1
    assert admitted >= 0.8 * (BURST + RATE * FLOOD_S)
    assert robot.link.counters.rate_limited == refusals[limited]
    # The loop kept its rate and its typical tick stayed on time. The tail is printed, not
    # asserted: on the shared 2-core machine it follows the other engineers' load.
    assert len(during) >= 0.8 * RATE_HZ * summary["sent_s"]
    assert percentile(during, 0.5) < 0.5 / RATE_HZ
