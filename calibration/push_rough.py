"""Beyond the paper: RG-CPG on rough ground, pushed sideways (issue 12).

For each quadruped gait (walk, trot, gallop) the RG-CPG — GD-CPG with the vestibular
feedback of Eq. 11–13 and the preset's Table IV gains — walks in the MuJoCo twin over a
random height field :data:`RELIEF` = 4 cm from its lowest to its highest point (±2 cm
about the middle; smoothed noise drawn from :data:`SEED`, :mod:`sim_stub.twin.ground`).
After :attr:`PushTrial.warmup` seconds of walking the trunk is pushed to its left: its
velocity across its own heading grows by Δv at once (:meth:`sim_stub.twin.batch.TwinBatch.push`).
The legs move with the trunk, so the push hands the whole robot an impulse J = M·Δv
(the twin's quadruped: M = 50 kg, so Δv = 0.5 m/s is J = 25 N·s, a firm shove).
A push is survived if the robot has not fallen (trunk tilted past 60° or below 45 % of
its stand height, :func:`sim_stub.twin.model.fallen`) :attr:`PushTrial.observe` seconds
after it. Every push of a gait, and a row with no push at all (the rough ground alone),
run together as one batch.

:func:`largest_survived` is the largest push for which that push and every smaller one
were survived: a robot that survives 0.6 m/s but fell at 0.4 m/s has not shown that it
can take 0.6 m/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from calibration.episode import CONTROL_RATE_HZ, layout_of, twin_of
from calibration.sensing import SHIPPED_IMU, SensedTwins
from controllers.gaits import gaits_for
from controllers.locomotion import GaitCommand, Locomotion
from sim_stub.twin.batch import TwinBatch

FloatArray = npt.NDArray[np.float64]

GAITS = ("walk", "trot", "gallop")
RELIEF = 0.04  # [m] lowest to highest point of the rough ground: ±2 cm
SEED = 12  # draws the rough ground


@dataclass(frozen=True)
class PushTrial:
    """How a gait is tried: push sizes Δv [m/s] and the seconds before and after."""

    pushes: tuple[float, ...]
    warmup: float  # [s] walking before the push (the gait's amplitudes rise, Eq. 1)
    observe: float  # [s] after the push


FULL = PushTrial(pushes=tuple(round(0.1 * k, 1) for k in range(1, 13)), warmup=6.0,
                 observe=4.0)
QUICK = PushTrial(pushes=(0.25, 0.5, 1.0), warmup=2.0, observe=1.5)


@dataclass(frozen=True)
class GaitPushes:
    """One gait's batch: per push whether it fell, when [s after the start], and how far
    the trunk was pushed sideways; the rough ground alone (no push) as row zero."""

    gait: str
    pushes: tuple[float, ...]  # [m/s], row 0 is 0.0: no push
    fell: tuple[bool, ...]
    fell_at: tuple[float, ...]  # [s], NaN if it stayed up
    sideways: tuple[float, ...]  # [m] trunk displacement across the heading, push to end
    speed: float  # [m/s] forward speed of the unpushed row over the run
    mass: float  # [kg] the whole robot: impulse = mass · push

    @property
    def rough_alone_fell(self) -> bool:
        return self.fell[0]


def largest_survived(pushes: Sequence[float], fell: Sequence[bool]) -> float:
    """The largest push [m/s] survived together with every smaller one; 0.0 if the
    smallest already fell. ``pushes`` ascending."""
    best = 0.0
    for push, down in zip(pushes, fell, strict=True):
        if down:
            break
        best = push
    return best


def push_gait(gait: str, trial: PushTrial, seed: int = SEED) -> GaitPushes:
    """Walk ``gait`` with RG-CPG on the rough ground and push each row (module docstring)."""
    if not trial.pushes or any(b <= a for a, b in zip(trial.pushes, trial.pushes[1:],
                                                      strict=False)):
        raise ValueError(f"pushes must be ascending and not empty, got {trial.pushes!r}")
    if min(trial.pushes) <= 0.0 or not trial.warmup > 0.0 or not trial.observe > 0.0:
        raise ValueError("pushes, warm-up and observation time must be positive")
    layout = layout_of("quadruped")
    if gait not in gaits_for(layout):
        raise ValueError(f"unknown gait {gait!r}; known: {', '.join(GAITS)}")
    pushes = (0.0, *trial.pushes)
    rows = len(pushes)
    twin = twin_of("quadruped", layout, "rough", seed, relief=RELIEF)
    loco = Locomotion(layout, gaits_for(layout), batch=rows, gait=gait)
    sims = TwinBatch(twin, rows)
    rate = CONTROL_RATE_HZ["quadruped"]
    dt = 1.0 / rate
    loop = SensedTwins(sims, SHIPPED_IMU["quadruped"], rate)
    push_tick, ticks = round(trial.warmup * rate), round((trial.warmup + trial.observe) * rate)
    command = GaitCommand(gait)
    sims.reset(loco.stand_pose())
    loop.start()
    fell_tick = np.full(rows, -1)
    at_push = np.zeros((rows, 3))
    for k in range(ticks):
        if k == push_tick:
            yaw = sims.attitude[:, 2]
            left = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros(rows)], axis=1)
            sims.push(left * np.asarray(pushes)[:, None])
            at_push = sims.position
        out = loco.step(dt, command, loop.attitude_seen)
        loop.tick(out.position, out.velocity)
        fell_tick[(fell_tick < 0) & sims.fell] = k
    end = sims.position
    yaw = sims.attitude[:, 2]
    moved = end - at_push
    sideways = -np.sin(yaw) * moved[:, 0] + np.cos(yaw) * moved[:, 1]
    fell_at = tuple(float((t + 1) * dt) if t >= 0 else float("nan") for t in fell_tick)
    return GaitPushes(gait, pushes, tuple(bool(f) for f in fell_tick >= 0), fell_at,
                      tuple(float(s) for s in sideways), float(end[0, 0] / (ticks * dt)),
                      float(np.sum(twin.model.body_mass)))


def push_table(results: Sequence[GaitPushes], trial: PushTrial) -> str:
    """The results as a plain-text table, one row per gait."""
    header = (f"RG-CPG quadruped on rough ground (relief {100 * RELIEF:.0f} cm, ±"
              f"{50 * RELIEF:.0f} cm, seed {SEED}), pushed to the left after "
              f"{trial.warmup:g} s, judged {trial.observe:g} s later")
    cols = ("gait", "rough alone", "speed [m/s]", "pushes Δv [m/s]: survived / fell",
            "largest survived [m/s]", "impulse [N·s]")
    rows = []
    for r in results:
        tried = " ".join(f"{p:.2g}{'✗' if f else '✓'}"
                         for p, f in zip(r.pushes[1:], r.fell[1:], strict=True))
        best = largest_survived(r.pushes[1:], r.fell[1:])
        rows.append((r.gait, "fell" if r.rough_alone_fell else "stands",
                     f"{r.speed:.3f}", tried,
                     f"{best:.2f}" if not r.rough_alone_fell else "—",
                     f"{best * r.mass:.1f}" if not r.rough_alone_fell else "—"))
    widths = [max(len(c), *(len(row[i]) for row in rows)) for i, c in enumerate(cols)]
    lines = [header, "  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)
