"""Yaw drift and the heading step in the physics twin: ``gaitd bench heading``.

The yaw feedback of :mod:`controllers.feedback` (Eq. 12's yaw term as a stride factor)
is judged by two measured experiments, never by a plot:

- **drift** — a gait walks ``drift`` seconds from rest with heading 0; its drift is the
  yaw at the end (the mean over the last gait cycle, so the within-cycle wobble does not
  count) and its peak the largest |yaw| after the first cycle. Target (issue 12): every
  hexapod gait |drift| < 0.1 rad over 30 s.
- **step** — a gait walks ``lead`` seconds at heading 0, then is commanded heading
  0.5 rad (as ``gaitd cmd heading 0.5`` does) and walks ``after`` seconds more; *reach* is
  the time from the command after which |yaw − 0.5| stays below 0.1 rad to the end of the
  run (NaN if it never settles), *final error* yaw − 0.5 over the last gait cycle. Target:
  reach ≤ 10 s on both robots' gaits.

Every run is :func:`simulate_heading`: the twin of :mod:`sim_stub.twin` closed loop with
the robot's :class:`controllers.locomotion.Locomotion`, each batch row its own k_y when
``gains`` carries arrays (so a k_y sweep is one batched run), deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from calibration.episode import CONTROL_RATE_HZ, Robot, layout_of, twin_of
from calibration.sensing import SHIPPED_IMU, SensedTwins
from controllers.feedback import FeedbackGains, wrap_angle
from controllers.gaits import gaits_for
from controllers.locomotion import GaitCommand, Locomotion
from sim_stub.twin.batch import TwinBatch

FloatArray = npt.NDArray[np.float64]

STEP_HEADING = 0.5  # [rad] the issue's `gaitd cmd heading 0.5`
TOLERANCE = 0.1  # [rad] within this of the heading counts as reached
REACH_LIMIT = 10.0  # [s] the time to reach it
DRIFT_LIMIT = 0.1  # [rad] the bound on |yaw drift| over 30 s
GAITS: dict[Robot, tuple[str, ...]] = {"hexapod": ("tripod", "tetrapod", "wave"),
                                       "quadruped": ("walk", "trot", "gallop")}


@dataclass(frozen=True)
class HeadingRunDurations:
    """Seconds of simulated time: the drift run, and the step run before and after the
    heading command."""

    drift: float
    lead: float
    after: float


FULL = HeadingRunDurations(drift=30.0, lead=5.0, after=15.0)
QUICK = HeadingRunDurations(drift=4.0, lead=1.0, after=3.0)  # drift > the wave's 3 s cycle


@dataclass(frozen=True)
class HeadingRun:
    """One run of ``batch`` rows sampled at the end of every control tick: ``times`` (T,)
    [s]; ``yaw`` (B, T) [rad] wrapped; ``x``, ``y`` (B, T) [m]; ``fell`` (B,);
    ``heading`` [rad] commanded from ``command_at`` [s] on (0 before); ``period`` [s] of
    the gait cycle."""

    robot: Robot
    gait: str
    times: FloatArray
    yaw: FloatArray
    x: FloatArray
    y: FloatArray
    fell: npt.NDArray[np.bool_]
    heading: float
    command_at: float
    period: float


def simulate_heading(robot: Robot, gait: str, gains: FeedbackGains | None, *,
                     seconds: float, heading: float = 0.0, command_at: float = 0.0,
                     batch: int = 1) -> HeadingRun:
    """Walk ``gait`` from rest for ``seconds``, heading 0 until ``command_at`` [s] and
    ``heading`` [rad] from then on. ``gains`` as in :class:`Locomotion` (None: the
    presets' own)."""
    layout = layout_of(robot)
    gaits = gaits_for(layout)
    if gait not in gaits:
        raise ValueError(f"unknown gait {gait!r} for the {robot}; known: {', '.join(gaits)}")
    rate = CONTROL_RATE_HZ[robot]
    ticks = round(seconds * rate)
    if ticks < 1 or not 0.0 <= command_at <= seconds:
        raise ValueError(f"need seconds ≥ 1/{rate:g} and 0 ≤ command_at ≤ seconds, got "
                         f"{seconds!r}, {command_at!r}")
    loco = Locomotion(layout, gaits, batch=batch, gains=gains, gait=gait)
    sims = TwinBatch(twin_of(robot, layout), batch)
    loop = SensedTwins(sims, SHIPPED_IMU[robot], rate)
    dt = 1.0 / rate
    sims.reset(loco.stand_pose())
    loop.start()
    before, turned = GaitCommand(gait), GaitCommand(gait, heading=heading)
    yaw, x, y = (np.empty((batch, ticks)) for _ in range(3))
    switch = round(command_at * rate)
    for k in range(ticks):
        out = loco.step(dt, turned if k >= switch else before, loop.attitude_seen)
        loop.tick(out.position, out.velocity)
        yaw[:, k] = sims.attitude[:, 2]
        x[:, k], y[:, k] = sims.position[:, 0], sims.position[:, 1]
    times = np.arange(1, ticks + 1, dtype=np.float64) * dt
    period = 1.0 / gaits[gait].frequency_hz
    return HeadingRun(robot, gait, times, yaw, x, y, sims.fell, heading, switch * dt, period)


# ---------------------------------------------------------------------- measures
def _last_cycle(run: HeadingRun) -> npt.NDArray[np.bool_]:
    out: npt.NDArray[np.bool_] = run.times > run.times[-1] - run.period
    return out


def _error(run: HeadingRun, row: int) -> FloatArray:
    """Yaw minus the heading in force [rad], wrapped, (T,)."""
    target = np.where(run.times > run.command_at, run.heading, 0.0)
    out: FloatArray = wrap_angle(run.yaw[row] - target)
    return out


def _speed(run: HeadingRun, row: int) -> float:
    """Distance from the start to the end of the run per second [m/s], whichever way."""
    return float(np.hypot(run.x[row, -1], run.y[row, -1]) / run.times[-1])


@dataclass(frozen=True)
class Drift:
    """Yaw drift of one row with heading 0 (module docstring)."""

    final: float  # [rad] mean yaw over the last gait cycle
    peak: float  # [rad] largest |yaw| after the first cycle
    speed: float  # [m/s]
    fell: bool

    @property
    def ok(self) -> bool:
        return not self.fell and abs(self.final) < DRIFT_LIMIT and self.peak < DRIFT_LIMIT


def drift_of(run: HeadingRun, row: int = 0) -> Drift:
    err = _error(run, row)
    settled = run.times > run.period
    return Drift(float(err[_last_cycle(run)].mean()),
                 float(np.abs(err[settled]).max()) if settled.any() else float("nan"),
                 _speed(run, row), bool(run.fell[row]))


@dataclass(frozen=True)
class Step:
    """Heading step response of one row (module docstring)."""

    reach: float  # [s] from the command until it stays within TOLERANCE; NaN: never
    final_error: float  # [rad] mean over the last gait cycle
    speed: float  # [m/s]
    fell: bool

    @property
    def ok(self) -> bool:
        return not self.fell and self.reach <= REACH_LIMIT


def step_of(run: HeadingRun, row: int = 0) -> Step:
    err = _error(run, row)
    after = run.times > run.command_at
    outside = np.where(after & (np.abs(err) >= TOLERANCE))[0]
    if outside.size == 0:
        reach = 0.0
    elif outside[-1] + 1 >= run.times.size:
        reach = float("nan")
    else:
        reach = float(run.times[outside[-1] + 1] - run.command_at)
    return Step(reach, float(err[_last_cycle(run)].mean()), _speed(run, row),
                bool(run.fell[row]))


# ---------------------------------------------------------------------- the bench
@dataclass(frozen=True)
class Row:
    """One table row: a gait with one k_y, its drift (hexapod only) and its step."""

    robot: Robot
    gait: str
    ky: float
    drift: Drift | None
    step: Step


def bench(gains: Mapping[Robot, Mapping[str, FeedbackGains]], durations: HeadingRunDurations,
          kys: Sequence[float] | None = None,
          only: Sequence[tuple[Robot, str]] | None = None) -> list[Row]:
    """Drift (hexapod gaits) and step (every gait) for each robot's ``gains`` per gait, or,
    with ``kys``, for each of those k_y in place of the gait's own (one batched run)."""
    rows = []
    for robot, names in GAITS.items():
        for gait in names:
            if only is not None and (robot, gait) not in only:
                continue
            own = gains[robot][gait]
            values = [float(own.ky)] if kys is None else [float(k) for k in kys]
            n = len(values)
            batch_gains = FeedbackGains(np.full(n, float(own.kp)), np.full(n, float(own.kr)),
                                        np.array(values))
            drift_run = (simulate_heading(robot, gait, batch_gains, seconds=durations.drift,
                                          batch=n) if robot == "hexapod" else None)
            step_run = simulate_heading(robot, gait, batch_gains,
                                        seconds=durations.lead + durations.after,
                                        heading=STEP_HEADING, command_at=durations.lead,
                                        batch=n)
            rows += [Row(robot, gait, ky, drift_of(drift_run, i) if drift_run else None,
                         step_of(step_run, i)) for i, ky in enumerate(values)]
    return rows


def _f(value: float, digits: int = 3) -> str:
    return "—" if math.isnan(value) else f"{value:+.{digits}f}"


def table(rows: Sequence[Row], durations: HeadingRunDurations) -> str:
    """The rows as a markdown table with a verdict per row against issue 12's targets."""
    head = (f"| robot | gait | k_y | drift at {durations.drift:g} s [rad] | peak abs yaw "
            f"[rad] | speed straight [m/s] | reach {STEP_HEADING:g} ± {TOLERANCE:g} rad [s] | "
            f"final error [rad] | speed turning [m/s] | verdict |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        d, s = r.drift, r.step
        problems = []
        if d is not None and not d.ok:
            problems.append("fell" if d.fell else "drifts")
        if not s.ok:
            problems.append("fell" if s.fell else
                            "never settles" if math.isnan(s.reach) else "slow")
        verdict = "ok" if not problems else ", ".join(dict.fromkeys(problems))
        reach = "—" if math.isnan(s.reach) else f"{s.reach:.2f}"
        lines.append(
            f"| {r.robot} | {r.gait} | {r.ky:g} | {_f(d.final) if d else '—'} | "
            f"{f'{d.peak:.3f}' if d else '—'} | {f'{d.speed:.3f}' if d else '—'} | "
            f"{reach} | {_f(s.final_error)} | "
            f"{s.speed:.3f} | {verdict} |")
    return "\n".join(lines)
