"""Shared helpers for the controller tests: run a gait and read the legs' signals back."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controllers.gaits import GaitPreset, gaits_for
from controllers.layout import RobotLayout
from controllers.locomotion import Attitude, GaitCommand, Locomotion

FloatArray = npt.NDArray[np.float64]


@dataclass
class Run:
    """Joint targets and velocities of a run, (ticks, n_joints), sampled every ``dt``."""

    layout: RobotLayout
    dt: float
    position: FloatArray
    velocity: FloatArray
    phase: FloatArray  # network phase per leg, (ticks, n_legs)

    def signal(self, role: str) -> tuple[FloatArray, FloatArray]:
        """Per-leg signal of ``role`` in signal space, (q − neutral)·direction [rad],
        and its rate, (ticks, n_legs); legs without the role give zeros."""
        n = len(self.layout.legs)
        out = np.zeros((self.position.shape[0], n))
        rate = np.zeros_like(out)
        for j, joint in enumerate(self.layout.joints):
            if joint.role == role:
                leg = self.layout.leg_index(joint.leg)
                out[:, leg] = (self.position[:, j] - joint.neutral) * joint.direction
                rate[:, leg] = self.velocity[:, j] * joint.direction
        return out, rate


def run(layout: RobotLayout, commands: list[tuple[float, GaitCommand]], dt: float,
        attitude: Attitude | None = None, loco: Locomotion | None = None) -> Run:
    """Step a Locomotion through ``commands`` = [(seconds, command), ...]."""
    loco = loco or Locomotion(layout, gaits_for(layout), gait=commands[0][1].gait)
    pos, vel, phase = [], [], []
    for seconds, command in commands:
        for _ in range(round(seconds / dt)):
            out = loco.step(dt, command, attitude)
            pos.append(out.position[0].copy())
            vel.append(out.velocity[0].copy())
            phase.append(loco._cpg.phase[0].copy())
    return Run(layout, dt, np.array(pos), np.array(vel), np.array(phase))


def touchdown_groups(result: Run, period: float) -> list[set[str]]:
    """Legs grouped by touchdown time over the last full cycle, in touchdown order.

    Touchdown is where the thigh signal stops falling and starts rising (§3.3): its rate
    turns from negative to non-negative. Legs within 2 % of a period touch down together.
    """
    _, rate = result.signal("thigh")
    ticks = rate.shape[0]
    window = round(period / result.dt)
    events: list[tuple[float, str]] = []
    for leg, name in enumerate(result.layout.leg_names):
        r = rate[ticks - window - 1:, leg]
        idx = np.nonzero((r[:-1] < 0.0) & (r[1:] >= 0.0))[0]
        assert len(idx) == 1, f"{name}: {len(idx)} touchdowns in one cycle"
        events.append((float(idx[0]) * result.dt, name))
    events.sort()
    groups: list[set[str]] = []
    last = -math.inf
    for t, name in events:
        if t - last > 0.02 * period:
            groups.append(set())
        groups[-1].add(name)
        last = t
    # A group split across the window's ends belongs together.
    if len(groups) > 1 and events[0][0] + period - events[-1][0] <= 0.02 * period:
        groups[0] |= groups.pop()
    return groups


def rotate_to(groups: list[set[str]], leg: str) -> list[set[str]]:
    """The cyclic sequence ``groups`` starting at the group that contains ``leg``."""
    start = next(i for i, g in enumerate(groups) if leg in g)
    return groups[start:] + groups[:start]


def period_of(preset: GaitPreset, speed: float = 1.0) -> float:
    return 1.0 / (preset.frequency_hz * speed)
