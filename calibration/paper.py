"""The paper's simulation experiments in the twin (§5.1–5.4): runs and their measures.

:func:`simulate` drives one robot in the MuJoCo twin (:mod:`sim_stub.twin`) closed loop
like :func:`calibration.episode.run_episodes`, but follows a gait *schedule* and records
what the figures need: per control tick the commanded gait, attitude, position, the
thigh angles (commanded and measured, in signal space, so rising = support, §3.3) and
the controller's support flags. The experiments:

- :func:`gait_runs` — the six gaits (Fig. 12, 15): speed, attitude, footfall order;
- :func:`transition_run` — walk → trot → gallop without stopping (Fig. 13):
  re-stabilisation time and pitch excursion after each switch;
- :func:`slope_runs` — the slope device (Fig. 17, 19) in trot and gallop (Table V),
  RG-CPG with and without its feedback;
- :func:`comparison_runs` — Matsuoka vs GD vs RG for walk and gallop (Tables VI, VII;
  Fig. 20–24): pitch and roll ranges, yaw drift, speed, fitness (Eq. 18).

:mod:`calibration.paper_report` turns these into the markdown report and its figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from calibration.episode import CONTROL_RATE_HZ, Robot, layout_of, shipped_gaits, twin_of
from calibration.fitness import fitness
from calibration.sensing import SHIPPED_IMU, SensedTwins
from controllers.feedback import FeedbackGains
from controllers.layout import RobotLayout
from controllers.locomotion import GaitCommand, Locomotion
from controllers.matsuoka import Matsuoka
from sim_stub.terrain import SlopeDevice
from sim_stub.twin.batch import TwinBatch

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Controller = Literal["matsuoka", "gdcpg"]

# Footfall sequences as §5.1 states them (groups touch down together, cyclic order).
PAPER_FOOTFALLS: dict[str, str] = {
    "walk": "FL – RR – FR – RL", "trot": "(FL, RR) – (FR, RL)",
    "gallop": "(FL, FR) – (RL, RR)", "tripod": "(FL, RL, MR) – (FR, RR, ML)",
    "tetrapod": "(FL, MR) – (ML, RR) – (RL, FR)", "wave": "FL – ML – RL – FR – MR – RR",
}
SIX_GAITS: tuple[tuple[Robot, str], ...] = (
    ("quadruped", "walk"), ("quadruped", "trot"), ("quadruped", "gallop"),
    ("hexapod", "tripod"), ("hexapod", "tetrapod"), ("hexapod", "wave"))
_GROUP_TOL = 0.05  # legs touching down within this fraction of a period form a group


@dataclass(frozen=True)
class Run:
    """One simulated run of ``batch`` rows, sampled at the end of every control tick.

    ``times`` (T,) [s]; ``gait`` (T,) the gait in force; ``roll``, ``pitch``, ``yaw``,
    ``x``, ``y`` (B, T) [rad, m]; ``thigh`` and ``thigh_target`` (B, T, n_legs) the
    measured and commanded thigh angles [rad] as (q − neutral)·direction; ``support``
    (B, T, n_legs) the controller's support flags; ``fallen`` (B, T) whether the row has
    fallen by then.
    """

    robot: Robot
    layout: RobotLayout
    times: FloatArray
    gait: tuple[str, ...]
    roll: FloatArray
    pitch: FloatArray
    yaw: FloatArray
    x: FloatArray
    y: FloatArray
    thigh: FloatArray
    thigh_target: FloatArray
    support: BoolArray
    fallen: BoolArray

    @property
    def fell(self) -> BoolArray:
        """Whether each row fell during the run, (B,)."""
        out: BoolArray = self.fallen[:, -1]
        return out

    def fell_at(self, row: int) -> float:
        """When row ``row`` fell [s], NaN if it did not."""
        hits = np.where(self.fallen[row])[0]
        return float(self.times[hits[0]]) if hits.size else float("nan")

    @property
    def forward_speed(self) -> FloatArray:
        """Distance made good along +x over the run per second [m/s], (B,)."""
        out: FloatArray = self.x[:, -1] / self.times[-1]
        return out

    @property
    def dt(self) -> float:
        return float(self.times[1] - self.times[0])


def simulate(robot: Robot, schedule: Sequence[tuple[str, float]], *,
             controller: Controller = "gdcpg", gains: FeedbackGains | None = None,
             batch: int = 1, feedback: bool = True, terrain: str = "flat") -> Run:
    """Walk ``schedule`` = [(gait, seconds), …] in the twin without stopping between gaits.

    ``gains`` as in :class:`controllers.locomotion.Locomotion` (None: the shipped
    description's, :func:`calibration.episode.shipped_gaits`);
    ``feedback`` False gives the controller no attitude (GD-CPG without vestibular
    feedback). The robot starts at rest in the first gait's stand pose at the origin.
    """
    if not schedule:
        raise ValueError("schedule must name at least one (gait, seconds) segment")
    layout = layout_of(robot)
    gaits = shipped_gaits(robot)
    first = schedule[0][0]
    ctrl: Locomotion | Matsuoka = (
        Matsuoka(layout, gaits, batch, gait=first) if controller == "matsuoka"
        else Locomotion(layout, gaits, batch=batch, gains=gains, gait=first))
    rate = CONTROL_RATE_HZ[robot]
    ticks = [round(seconds * rate) for _, seconds in schedule]
    if min(ticks) < 1:
        raise ValueError(f"every segment must last at least one tick (1/{rate:g} s)")
    sims = TwinBatch(twin_of(robot, layout, terrain), batch)
    loop = SensedTwins(sims, SHIPPED_IMU[robot], rate)
    dt = 1.0 / rate
    sims.reset(ctrl.stand_pose())
    loop.start()
    thighs = [layout.joint_names.index(f"{leg}_thigh") for leg in layout.leg_names]
    neutral = layout.joint_array("neutral")[thighs]
    direction = layout.joint_array("direction")[thighs]
    total = sum(ticks)
    att = np.empty((batch, total, 3))
    pos = np.empty((batch, total, 2))
    thigh, target = np.empty((batch, total, len(thighs))), np.empty((batch, total, len(thighs)))
    support = np.empty((batch, total, len(thighs)), dtype=bool)
    fallen = np.empty((batch, total), dtype=bool)
    names: list[str] = []
    k = 0
    for (gait, _), n in zip(schedule, ticks, strict=True):
        command = GaitCommand(gait)
        for _ in range(n):
            out = ctrl.step(dt, command, loop.attitude_seen if feedback else None)
            loop.tick(out.position, out.velocity)
            att[:, k] = sims.attitude
            pos[:, k] = sims.position[:, :2]
            thigh[:, k] = (sims.joint_positions[:, thighs] - neutral) * direction
            target[:, k] = (out.position[:, thighs] - neutral) * direction
            support[:, k] = ctrl.support
            fallen[:, k] = sims.fell
            names.append(gait)
            k += 1
    times = np.arange(1, total + 1, dtype=np.float64) * dt
    return Run(robot, layout, times, tuple(names), att[..., 0], att[..., 1], att[..., 2],
               pos[..., 0], pos[..., 1], thigh, target, support, fallen)


# ---------------------------------------------------------------------- measures
def period_of(robot: Robot, gait: str) -> float:
    """Gait cycle [s] of a preset at speed 1."""
    return 1.0 / shipped_gaits(robot)[gait].frequency_hz


def footfalls(run: Run, period: float, row: int = 0) -> list[frozenset[str]]:
    """Touchdown groups of the last cycle, in order: each leg's last support rising edge
    (within the last 1.5 cycles), sorted, legs within 5 % of a cycle grouped."""
    start = run.times[-1] - 1.5 * period
    events = []
    for i, leg in enumerate(run.layout.leg_names):
        s = run.support[row, :, i]
        edges = [e for e in np.where(~s[:-1] & s[1:])[0] + 1 if run.times[e] > start]
        if edges:
            events.append((float(run.times[edges[-1]]), leg))
    events.sort()
    groups: list[list[tuple[float, str]]] = []
    for t, leg in events:
        if groups and t - groups[-1][0][0] < _GROUP_TOL * period:
            groups[-1].append((t, leg))
        else:
            groups.append([(t, leg)])
    return [frozenset(leg for _, leg in g) for g in groups]


def format_footfalls(groups: Sequence[frozenset[str]], order: Sequence[str]) -> str:
    """"(FL, RR) – (FR, RL)": legs in ``order`` inside a group, the cycle started at the
    group of ``order[0]``."""
    first = next((i for i, g in enumerate(groups) if order[0] in g), 0)
    groups = [*groups[first:], *groups[:first]]

    def one(g: frozenset[str]) -> str:
        names = [leg for leg in order if leg in g]
        return names[0] if len(names) == 1 else f"({', '.join(names)})"
    return " – ".join(one(g) for g in groups)


def same_cycle(groups: Sequence[frozenset[str]], text: str) -> bool:
    """Whether ``groups`` is the sequence ``text`` (as :data:`PAPER_FOOTFALLS`), up to
    where the cycle starts."""
    wanted = [frozenset(p.strip(" ()").replace(" ", "").split(",")) for p in text.split("–")]
    if len(groups) != len(wanted):
        return False
    n = len(wanted)
    return any(all(groups[(i + s) % n] == wanted[i] for i in range(n)) for s in range(n))


# A switch has settled when the thighs repeat within 5 % of their swing. The twin's thighs
# never do for long, even in a steady gait: their largest repeat error is 7-8 % of the swing
# in a steady trot (median 0.7 %), and the 5 % rule applied to a steady 24 s trot from t = 4 s
# "settles" only after 13-18 s. So the twin's thighs are also measured against the new gait's
# own steady state: its largest repeat error over the segment's last STEADY_S (its last third
# if shorter), with a margin for that window being short.
SETTLE_TOL = 0.05
STEADY_S = 4.0  # [s]
STEADY_MARGIN = 1.25


def repeat_error(signal: FloatArray, times: FloatArray, period: float, *, start: float,
                 end: float) -> FloatArray:
    """max over columns |θ(τ + T) − θ(τ)| for τ ∈ [``start``, ``end`` − T] of ``signal``
    (T, n): how far each sample misses the same point one ``period`` later [rad]."""
    dt = float(times[1] - times[0])
    shift = round(period / dt)
    lo, hi = int(np.searchsorted(times, start)), int(np.searchsorted(times, end))
    if hi - shift <= lo:
        return np.empty(0)
    out: FloatArray = np.abs(signal[lo + shift: hi] - signal[lo: hi - shift]).max(axis=1)
    return out


def periodic_from(signal: FloatArray, times: FloatArray, period: float, *, start: float,
                  end: float, tol: float) -> float:
    """First time t ≥ ``start`` from which ``signal`` (T, n) repeats after one ``period``
    within ``tol`` up to ``end`` [s]: max |θ(τ + T) − θ(τ)| < tol for τ ∈ [t, end − T].
    NaN if it never does."""
    err = repeat_error(signal, times, period, start=start, end=end)
    if err.size == 0:
        return float("nan")
    lo = int(np.searchsorted(times, start))
    bad = np.where(err >= tol)[0]
    if bad.size == 0:
        return float(times[lo])
    if bad[-1] + 1 >= err.size:
        return float("nan")
    return float(times[lo + bad[-1] + 1])


@dataclass(frozen=True)
class WalkOutcome:
    """How one row of a run walked: its attitude ranges [rad] from ``settle`` seconds until
    the end or its fall, yaw and sideways drift at the same moment, its speed and its score."""

    pitch: tuple[float, float]
    roll: tuple[float, float]
    yaw_end: float  # [rad] yaw at the end (start heading 0)
    yaw_mean: float  # [rad]
    y_end: float  # [m] sideways drift
    speed: float  # [m/s], over the whole run
    fitness: float  # Eq. 18, whole run (−inf: fell)
    fell_at: float  # [s], NaN if it stayed up

    @property
    def fell(self) -> bool:
        return not np.isnan(self.fell_at)


def outcome_of(run: Run, row: int, settle: float) -> WalkOutcome:
    fell_at = run.fell_at(row)
    keep = (run.times >= settle) & ~(run.times >= fell_at)
    last = int(np.where(keep)[0][-1]) if keep.any() else -1
    score = float(fitness(_RowView(run, row))[0])
    return WalkOutcome(
        (float(run.pitch[row, keep].min()), float(run.pitch[row, keep].max())),
        (float(run.roll[row, keep].min()), float(run.roll[row, keep].max())),
        float(run.yaw[row, last]), float(run.yaw[row, keep].mean()), float(run.y[row, last]),
        float(run.forward_speed[row]), score, fell_at)


@dataclass(frozen=True)
class _RowView:
    """One row of a :class:`Run` as the episodes :func:`calibration.fitness.fitness` reads."""

    run: Run
    row: int

    def _pick(self, a: FloatArray) -> FloatArray:
        return a[self.row: self.row + 1]

    @property
    def times(self) -> FloatArray:
        return self.run.times

    @property
    def pitch(self) -> FloatArray:
        return self._pick(self.run.pitch)

    @property
    def roll(self) -> FloatArray:
        return self._pick(self.run.roll)

    @property
    def yaw(self) -> FloatArray:
        return self._pick(self.run.yaw)

    @property
    def forward_speed(self) -> FloatArray:
        return self._pick(self.run.forward_speed)

    @property
    def fell(self) -> BoolArray:
        out: BoolArray = self.run.fell[self.row: self.row + 1]
        return out


# ---------------------------------------------------------------------- experiments
def gait_runs(seconds: float) -> dict[str, Run]:
    """Each of the six gaits alone, GD-CPG without feedback, ``seconds`` long."""
    return {gait: simulate(robot, [(gait, seconds)], feedback=False)
            for robot, gait in SIX_GAITS}


@dataclass(frozen=True)
class Switch:
    """One gait change of the transition run."""

    at: float  # [s]
    before: str
    after: str
    target_settles: float  # [s] after the switch until the commanded thighs repeat
    twin_settles: float  # [s] until the measured thighs repeat
    twin_steady: float  # [s] until they repeat as closely as the new gait's steady state
    pitch_excursion: float  # [rad] peak-to-peak pitch over ``window`` after the switch
    window: float  # [s]


def transition_run(seconds: float, feedback: bool) -> tuple[Run, list[Switch]]:
    """Walk → trot → gallop, ``seconds`` each (§5.1.1): GD-CPG without feedback as the
    paper runs it, or with ``feedback`` the RG-CPG with the shipped gains (tuned, else
    Table IV)."""
    order = ("walk", "trot", "gallop")
    run = simulate("quadruped", [(g, seconds) for g in order], feedback=feedback)
    switches = []
    window = min(3.0, seconds)
    for i in range(1, len(order)):
        at, end = i * seconds, (i + 1) * seconds
        period = period_of("quadruped", order[i])
        settle: list[float] = []
        last = (run.times > end - period) & (run.times <= end)
        for signal in (run.thigh_target[0], run.thigh[0]):
            tol = SETTLE_TOL * float(np.ptp(signal[last], axis=0).max())
            settle.append(periodic_from(signal, run.times, period, start=at, end=end, tol=tol)
                          - at)
        steady_err = repeat_error(run.thigh[0], run.times, period,
                                  start=end - min(STEADY_S, seconds / 3), end=end)
        steady = float("nan")
        if steady_err.size:
            steady_tol = max(SETTLE_TOL * float(np.ptp(run.thigh[0][last], axis=0).max()),
                             STEADY_MARGIN * float(steady_err.max()))
            steady = periodic_from(run.thigh[0], run.times, period, start=at, end=end,
                                   tol=steady_tol) - at
        span = (run.times > at) & (run.times <= at + window)
        switches.append(Switch(at, order[i - 1], order[i], settle[0], settle[1], steady,
                               float(np.ptp(run.pitch[0, span])), window))
    return run, switches


@dataclass(frozen=True)
class SlopeCrossing:
    """One row of a slope run: where the trunk pitched and whether it crossed."""

    label: str
    crossed: bool  # trunk beyond the down-ramp's foot
    fell: bool
    up_pitch: float  # [rad] mean pitch with the trunk over the up-ramp (< 0: nose up)
    down_pitch: float  # [rad] mean pitch over the down-ramp
    flat_pitch: float  # [rad] mean pitch before the device
    time_to_cross: float  # [s], NaN if it did not
    farthest: float  # [m] largest trunk x reached


def slope_device_x() -> tuple[float, float, float, float]:
    """x [m] where the up-ramp starts, the platform starts and ends, the down-ramp ends."""
    dev = SlopeDevice()
    run = dev.ramp_length * np.cos(dev.incline)
    a = dev.start
    return a, a + run, a + run + dev.platform_length, a + 2 * run + dev.platform_length


def slope_runs(seconds: float) -> dict[str, tuple[Run, list[SlopeCrossing]]]:
    """Trot and gallop of Table V over the slope device: row 0 RG-CPG (shipped gains:
    tuned, else Table V), row 1 the same with the feedback gains at zero (GD-CPG)."""
    out = {}
    a, b, c, d = slope_device_x()
    for gait in ("trot-slope", "gallop-slope"):
        preset = shipped_gaits("quadruped")[gait].gains
        gains = FeedbackGains(np.array([float(preset.kp), 0.0]),
                              np.array([float(preset.kr), 0.0]),
                              np.array([float(preset.ky), 0.0]))
        run = simulate("quadruped", [(gait, seconds)], gains=gains, batch=2, terrain="slope")
        rows = []
        for row, label in enumerate(("RG-CPG", "GD-CPG")):
            x, p = run.x[row], run.pitch[row]

            def mean_over(lo: float, hi: float, x: FloatArray = x, p: FloatArray = p) -> float:
                m = (x >= lo) & (x < hi)
                return float(p[m].mean()) if m.any() else float("nan")

            past = np.where(x > d)[0]
            rows.append(SlopeCrossing(
                label, bool(past.size), bool(run.fell[row]), mean_over(a, b), mean_over(c, d),
                mean_over(-1.0, a), float(run.times[past[0]]) if past.size else float("nan"),
                float(x.max())))
        out[gait] = (run, rows)
    return out


CONTROLLERS = ("Matsuoka-CPG", "GD-CPG", "RG-CPG")


def comparison_runs(seconds: float, settle: float) -> dict[str, tuple[list[Run],
                                                                      dict[str, WalkOutcome]]]:
    """Walk and gallop under the three controllers (§5.4): Matsuoka and GD-CPG on the
    Table VI presets without feedback, RG-CPG on Table VII's with its gains."""
    out = {}
    for gait in ("walk", "gallop"):
        matsuoka = simulate("quadruped", [(f"{gait}-gd", seconds)], controller="matsuoka",
                            feedback=False)
        gd = simulate("quadruped", [(f"{gait}-gd", seconds)], feedback=False)
        rg = simulate("quadruped", [(f"{gait}-rg", seconds)])
        runs = [matsuoka, gd, rg]
        out[gait] = (runs, {name: outcome_of(r, 0, settle)
                            for name, r in zip(CONTROLLERS, runs, strict=True)})
    return out
