"""A synthetic control loop that feeds a Recorder the way the service will (issue 7 tests).

The values are a deterministic function of the tick number, so a test can compare what
it fed with what the file holds, exactly. As a script it plays the service that dies:

    python recording_driver.py TARGET ROBOT SECONDS RATE_HZ group|self

feeds a recording at RATE_HZ for SECONDS, prints how many ticks the recorder accepted
and about how many of them it had not read yet, then SIGKILLs, mid-run, its whole
process group and the recorder (a power cut) or only itself (the service
crashed, the recorder outlives it).
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.records import RecordLayout, TickCodec

ROBOTS = ("hexapod", "quadruped")
GAITS = {"hexapod": "tripod", "quadruped": "trot"}
SOFTWARE = "0.1.0-test"


def robot_layout(robot: str) -> tuple[RecordLayout, str]:
    """Layout and description TOML of a shipped robot."""
    path = shipped_description_path(robot)
    description = load_description(path)
    layout = RecordLayout(description.robot_id, tuple(j.name for j in description.joints),
                          tuple(leg.name for leg in description.legs))
    return layout, path.read_text(encoding="utf-8")


class SyntheticLoop:
    """Tick ``k`` of a robot walking one gait at ``rate_hz``, with the odd event: an
    overrun every 97 ticks (dt of three periods), no attitude every 50 ticks, a stale
    one every 30, a measurement missing every 7, two commands (one refused), a status
    every 50 ticks, an error-level log at tick 100."""

    def __init__(self, layout: RecordLayout, gait: str, rate_hz: float) -> None:
        self.layout = layout
        self.gait = gait
        self.rate_hz = rate_hz
        n_legs, n_joints = len(layout.leg_names), len(layout.joint_names)
        self._offsets = np.linspace(0.0, math.pi, n_legs, endpoint=False)
        self._leg_of = np.arange(n_joints) * n_legs // n_joints
        self._bias = 0.01 * np.arange(n_joints)

    def tick_values(self, k: int) -> dict[str, Any]:
        period = 1.0 / self.rate_hz
        t = k * period
        phase = np.mod(2 * math.pi * 1.5 * t + self._offsets, 2 * math.pi)
        target = 0.3 * np.sin(phase[self._leg_of]) + self._bias
        measured = target - 0.001
        if k % 7 == 0:
            measured = measured.copy()
            measured[0] = math.nan
        return {
            "tick": k, "t": t, "dt": 3 * period if k % 97 == 96 else period,
            "lateness_us": 40.0 + 10.0 * math.sin(k), "mode": "standup" if k < 20 else "walk",
            "gait": self.gait, "target": target, "measured": measured, "phase": phase,
            "amplitude": np.full(len(phase), min(1.0, t)), "offset": np.zeros(len(phase)),
            "feed": 0.01 * np.sin(phase), "support": np.cos(phase) > 0, "duty": 0.75,
            "attitude": None if k % 50 == 0 else (0.02 * math.sin(t), 0.01 * math.cos(t),
                                                  0.1 * t),
            "stale": k % 30 == 0,
            "command": {"gait": self.gait, "speed": 0.5 if k < 200 else 0.8, "heading": 0.0},
        }

    def events(self, rec: Recorder, k: int, t: float) -> None:
        if k == 5:
            rec.command(t, "walk", {}, {"ok": True})
        if k == 150:
            rec.command(t, "gait", {"gait": "bogus"}, {"ok": False, "error": "unknown gait"})
        if k % 50 == 0:
            rec.status(t, {"mode": "walk", "tick": k, "faults": []})
        if k == 100:
            rec.log(t, "error", "gaitd.safety", "servo FL_knee over temperature")

    def tf_count(self, ticks: int, period_ns: int = 20_000_000, placed: bool = True) -> int:
        """world → base_link ``/tf`` messages the recorder writes for ticks 0..ticks-1: the
        first tick with an attitude, then the first one at least ``period_ns`` after the
        last written; with ``placed`` False, the ticks it writes the joint frames at (the
        same rule, attitude or not)."""
        count, due = 0, 0
        for k in range(ticks):
            ns = round(k / self.rate_hz * 1e9)
            if (self.tick_values(k)["attitude"] is not None or not placed) and ns >= due:
                count, due = count + 1, ns + period_ns
        return count

    def frame_count(self, ticks: int) -> int:
        """All ``/tf`` messages for ticks 0..ticks-1: base_link, and a frame per joint."""
        joints = len(self.layout.joint_names)
        return self.tf_count(ticks) + joints * self.tf_count(ticks, placed=False)

    @staticmethod
    def event_count(start: int, stop: int) -> int:
        """Commands, status and log records :meth:`events` makes for ticks start..stop-1."""
        ticks = range(start, stop)
        return sum((k in (5, 150)) + (k % 50 == 0) + (k == 100) for k in ticks)

    def run(self, rec: Recorder, ticks: int, *, start: int = 0, paced: bool = True) -> int:
        """Feed ``ticks`` ticks from ``start``; paced at the rate or back to back.
        Returns how many the recorder accepted."""
        accepted = 0
        begin = time.monotonic()
        for k in range(start, start + ticks):
            values = self.tick_values(k)
            tick, t = values.pop("tick"), values.pop("t")
            accepted += rec.tick(tick, t, **values)
            self.events(rec, k, t)
            if paced:
                delay = begin + (k - start + 1) / self.rate_hz - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
        return accepted


def main(argv: list[str]) -> None:
    target, robot, victims = argv[0], argv[1], argv[4]
    seconds, rate = float(argv[2]), float(argv[3])
    layout, toml = robot_layout(robot)
    rec = Recorder.start(Path(target), layout, toml, SOFTWARE)
    loop = SyntheticLoop(layout, GAITS[robot], rate)
    accepted = loop.run(rec, int(seconds * rate))
    in_pipe = rec.backlog // TickCodec(layout).frame_size  # not yet read by the recorder
    print(accepted, in_pipe, flush=True)
    if victims == "group":  # a power cut: the recorder too, in its own process group
        os.kill(rec.pid, signal.SIGKILL)
        os.killpg(os.getpgrp(), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


if __name__ == "__main__":
    main(sys.argv[1:])
