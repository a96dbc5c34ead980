"""Second-process half of the socketcand test: the real driver, over python-can socketcand.

Run as ``python mitcan_remote.py PORT CHANNEL``; enables the leg, drives it to a target
for 0.4 s, disables it and prints one JSON line with what it measured.
"""

from __future__ import annotations

import json
import sys
import time

import can
import numpy as np
from mitcan_rig import leg_joints

from drivers.mit_can import MitCanDriver

TARGET = [0.2, 0.8, -1.2]


def main(port: int, channel: str) -> int:
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel=channel)
    try:
        driver = MitCanDriver(bus, leg_joints(channel), name=channel)
        driver.enable(timeout=1.0, ramp=0.05)
        start = time.monotonic()
        while (now := time.monotonic()) - start < 0.4:
            driver.collect(now)
            driver.send(np.array(TARGET), np.zeros(3), now)
            time.sleep(0.004)
        time.sleep(0.02)
        driver.collect(time.monotonic())
        health = driver.health
        positions = driver.positions.tolist()
        driver.disable(timeout=1.0)
    finally:
        bus.shutdown()
    print(
        json.dumps(
            {
                "positions": positions,
                "responding": [m.responding for m in health.motors],
                "ok": health.ok,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), sys.argv[2]))
