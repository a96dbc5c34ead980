"""The locomotion pipeline: command and attitude in, joint targets out (§3–4, docs/design.md §3).

One :meth:`Locomotion.step` is, for every batch row at once:

1. apply the command (gait preset, speed and amplitude scales, stop) as *targets* of the
   GD-CPG network, so that changes pass through its filters (Eq. 1) and never jump;
2. advance the network exactly by ``dt`` (:class:`controllers.cpg.GDCPG`);
3. warp the phase by the duty factor (Eq. 4), form the thigh signal c + r·sin w, the
   knee and ankle half-waves (Eq. 5, 6) and the vestibular feedback (Eq. 11–13: pitch and
   roll as an offset, yaw as each leg's stride factor, :mod:`controllers.feedback`);
4. scale to joint radians (``neutral + direction·scale·signal``) and clip to the limits.

Velocities are the exact time derivative of the signals (the feedback is taken as
constant over a tick). Deterministic: the same inputs give bit-identical outputs, and
:meth:`~Locomotion.snapshot` / :meth:`~Locomotion.restore` make a replay bit-exact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from controllers import mapping
from controllers.cpg import GDCPG, CPGState
from controllers.exact import rowwise
from controllers.feedback import (
    Attitude,
    FeedbackGains,
    follow_stride,
    leg_signs,
    stride_factors,
    wrap_angle,
)
from controllers.gaits import GaitPreset
from controllers.layout import RobotLayout

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "Attitude",
    "FeedbackGains",
    "GaitCommand",
    "JointTargets",
    "Locomotion",
    "LocomotionState",
]

MAX_SPEED_SCALE = 3.0
MAX_AMPLITUDE_SCALE = 2.0
_STOPPED = 1e-4  # amplitude (CPG units) below which a stopped robot counts as standing


@dataclass(frozen=True)
class GaitCommand:
    """What the operator wants (validated on construction).

    ``gait`` names a preset; ``speed`` scales its frequency (0, 3]; ``amplitude`` scales
    its thigh, knee and ankle amplitudes [0, 2]; ``heading`` [rad] is the yaw the
    feedback holds (Eq. 12); ``walking`` False stops: amplitudes go smoothly to zero and
    the robot ends in its stand pose (neutral + offsets).
    """

    gait: str
    speed: float = 1.0
    amplitude: float = 1.0
    heading: float = 0.0
    walking: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.gait, str) or not self.gait:
            raise ValueError(f"GaitCommand: gait must be a non-empty string, got {self.gait!r}")
        for name in ("speed", "amplitude", "heading"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ValueError(f"GaitCommand: {name} must be a finite number, got {value!r}")
        if not 0.0 < self.speed <= MAX_SPEED_SCALE:
            raise ValueError(f"GaitCommand: speed must be in (0, {MAX_SPEED_SCALE}], "
                             f"got {self.speed}")
        if not 0.0 <= self.amplitude <= MAX_AMPLITUDE_SCALE:
            raise ValueError(f"GaitCommand: amplitude must be in [0, {MAX_AMPLITUDE_SCALE}], "
                             f"got {self.amplitude}")
        if not isinstance(self.walking, bool):
            raise ValueError(f"GaitCommand: walking must be a bool, got {self.walking!r}")


class JointTargets(NamedTuple):
    """Joint position targets [rad] and velocity feed-forward [rad/s], (batch, n_joints)
    each, in ``layout.joints`` order."""

    position: FloatArray
    velocity: FloatArray


@dataclass(frozen=True)
class LocomotionState:
    """An immutable snapshot of a :class:`Locomotion` (see :meth:`Locomotion.restore`)."""

    cpg: CPGState
    command: GaitCommand | None
    gait: str
    attitude: FloatArray  # pitch, roll, yaw error in force, (batch, 3)
    feed: FloatArray
    stride: FloatArray  # yaw stride factor and its rate, (batch, n_legs, 2)
    stride_target: FloatArray  # (batch, n_legs)
    cos_w: FloatArray


class Locomotion:
    """GD-CPG locomotion for one robot layout and its gait presets, B rows at once.

    ``gaits`` maps names to presets covering exactly the layout's legs. ``gains``
    overrides every preset's feedback gains (floats or (batch,) arrays, e.g. one DE
    individual per row); ``None`` uses each preset's own. ``gait`` is the preset the robot
    stands in before the first command (default: the first). Starts standing, stopped.
    """

    def __init__(self, layout: RobotLayout, gaits: Mapping[str, GaitPreset], batch: int = 1,
                 gains: FeedbackGains | None = None, *, gait: str | None = None) -> None:
        if not gaits:
            raise ValueError("gaits must name at least one preset")
        legs = layout.leg_names
        for preset in gaits.values():
            if sorted(preset.legs) != sorted(legs):
                raise ValueError(f"gait {preset.name!r} covers legs {sorted(preset.legs)}, "
                                 f"the layout has {sorted(legs)}")
        self.layout, self.batch = layout, batch
        self._gaits = dict(gaits)
        self._gains = gains
        self._signs = leg_signs(layout.legs)
        if gains is not None:
            gains.matrix(self._signs, batch)  # shape check before anything is built
        n, nj = len(legs), len(layout.joints)
        self._n = n
        if gait is not None:
            self.check_gait(gait)
        first = self._gaits[gait] if gait is not None else next(iter(self._gaits.values()))
        self._cpg = GDCPG(n, first.mu / first.step_length, first.a / first.step_length, batch,
                          pattern_rate=first.pattern_rate / first.step_length,
                          amplitude_channels=3)
        self._preset = first
        self._command: GaitCommand | None = None
        self._walking = False
        self._set_targets(first, speed=1.0, amplitude=0.0)
        self._cpg.reset(phase=-self._lags(first), amplitude=0.0, offset=first.offset)
        # Leg-signal vector X of controllers.mapping.joint_matrix, filled in place, and
        # the shape factors M = [sin w, h, h], N = [cos w·ẇ, h', h'] that multiply the
        # amplitudes (thigh, knee, ankle) block-wise.
        self._x = np.zeros((batch, mapping.BLOCKS * n + 4))
        self._x[:, -1] = 1.0
        blocks = self._x[:, : mapping.BLOCKS * n].reshape(batch, mapping.BLOCKS, n)
        self._x_pos = blocks[:, mapping.POS: mapping.POS + 3]
        self._x_amp_rate = blocks[:, mapping.AMP_RATE: mapping.AMP_RATE + 3]
        self._x_shape_rate = blocks[:, mapping.SHAPE_RATE: mapping.SHAPE_RATE + 3]
        self._x_offset = blocks[:, mapping.OFFSET]
        self._x_offset_rate = blocks[:, mapping.OFFSET_RATE]
        self._x_feed = blocks[:, mapping.FEED]
        self._x_att = self._x[:, mapping.BLOCKS * n: mapping.BLOCKS * n + 3]
        # Yaw stride factor per leg, its target and its rate (controllers.feedback).
        self._stride = np.zeros((batch, n, 2))
        self._stride[..., 0] = 1.0
        self._stride_target = np.ones((batch, n))
        self._shape, self._shape_rate = np.zeros((batch, 3, n)), np.zeros((batch, 3, n))
        self._cos, self._low = np.ones((batch, n)), np.zeros((batch, n))
        # Gains shared by all rows fold into the joint matrix; per-row gains (a DE
        # population) go through the FEED block, one matmul per tick.
        self._shared = gains is None or all(
            np.ndim(getattr(gains, k)) == 0 for k in ("kp", "kr", "ky"))
        self._limits = layout.limits
        self._nj = nj
        self._feed_on = False
        self._use_gains(first)

    # ------------------------------------------------------------------ commands
    def check_gait(self, name: str) -> None:
        """Raise ValueError naming the known gaits if ``name`` is not one of them."""
        if name not in self._gaits:
            raise ValueError(f"unknown gait {name!r}; known gaits: {', '.join(self._gaits)}")

    def _lags(self, preset: GaitPreset) -> FloatArray:
        return np.array([preset.lag(leg) for leg in self.layout.leg_names])

    def _use_gains(self, preset: GaitPreset) -> None:
        """Feedback weights of Eq. 12 (pitch and roll (batch, 2, n), yaw (batch, n)) and
        the joint matrix that uses them."""
        gains = self._gains or preset.gains
        self._weights = gains.matrix(self._signs, self.batch)
        self._yaw_weights = gains.yaw_weights(self._signs, self.batch)
        shared = self._weights[0] if self._shared else None
        self._g = mapping.joint_matrix(self.layout, shared)

    def _set_targets(self, preset: GaitPreset, speed: float, amplitude: float) -> None:
        per_s = 1.0 / preset.step_length
        self._cpg.set_rates(preset.mu * per_s, preset.a * per_s, preset.pattern_rate * per_s)
        amps = np.array([preset.thigh, preset.knee, preset.ankle]) * amplitude
        self._cpg.set_targets(preset.omega * per_s * speed, amps[:, None], preset.offset,
                              self._lags(preset), preset.duty)

    def _apply(self, command: GaitCommand) -> None:
        """Make ``command`` the one in force; new targets only if it changes them."""
        self.check_gait(command.gait)
        preset = self._gaits[command.gait]
        last = self._command
        if (last is None or last.gait != command.gait or last.speed != command.speed
                or last.amplitude != command.amplitude or last.walking != command.walking):
            amplitude = command.amplitude if command.walking else 0.0
            if preset is not self._preset:
                self._use_gains(preset)
            self._set_targets(preset, command.speed, amplitude)
            self._preset = preset
        self._walking = command.walking
        self._command = command

    # ------------------------------------------------------------------ the tick
    def step(self, dt: float, command: GaitCommand,
             attitude: Attitude | FloatArray | None) -> JointTargets:
        """Advance by ``dt`` [s] under ``command``; ``attitude`` None turns feedback off.

        ``attitude`` is one :class:`Attitude` for every row, or a (batch, 3) array of
        roll, pitch, yaw [rad], one row each (a population, each in its own simulation).
        """
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be a finite number ≥ 0 [s], got {dt!r}")
        rows = None if attitude is None or isinstance(attitude, Attitude) \
            else self._attitude_rows(attitude)
        last = self._command
        if command is not last:
            if not isinstance(command, GaitCommand):
                raise ValueError(f"command must be a GaitCommand, got {type(command).__name__}")
            self._apply(command)
        cpg = self._cpg
        cpg.step(dt)
        w, w_rate = cpg.warped()
        shape, shape_rate, low = self._shape, self._shape_rate, self._low
        sin_w, cos_w = np.sin(w, out=shape[:, 0]), np.cos(w, out=self._cos)
        # Thigh c + r·sin w (Eq. 1, 4); knee, ankle A·h with h = min(cos w, 0)² (Eq. 5, 6).
        np.minimum(cos_w, 0.0, out=low)
        np.multiply(low, low, out=shape[:, 1])
        shape[:, 2] = shape[:, 1]
        np.multiply(cpg.amplitudes, shape, out=self._x_pos)
        self._x_offset[...] = cpg.offset
        # Rates: Ȧ·shape + A·shape', with (sin w)' = cos w·ẇ and h' = min(cos w, 0)·sin w·ẇ
        # (= −ḣ/2; the joint matrix holds the −2).
        np.multiply(cos_w, w_rate, out=shape_rate[:, 0])
        np.multiply(low, sin_w, out=shape_rate[:, 1])
        shape_rate[:, 1] *= w_rate
        shape_rate[:, 2] = shape_rate[:, 1]
        np.multiply(cpg.amplitude_rates, shape, out=self._x_amp_rate)
        np.multiply(cpg.amplitudes, shape_rate, out=self._x_shape_rate)
        self._x_offset_rate[...] = cpg.offset_rate
        self._feedback(dt, attitude, rows)
        out = rowwise(self._x, self._g)
        raw, velocity = out[:, : self._nj], out[:, self._nj:]
        return JointTargets(self._limits.clamp_targets(raw, velocity), velocity)

    def _feedback(self, dt: float, attitude: Attitude | FloatArray | None,
                  rows: FloatArray | None) -> None:
        """Eq. 11–13 into X: the pitch and roll feed, and the yaw stride factors that
        scale the thigh entries (:mod:`controllers.feedback`)."""
        heading = self._command.heading if self._command is not None else 0.0
        if isinstance(attitude, Attitude):
            self._x_att[...] = (attitude.pitch, attitude.roll,  # Eq. 12 inputs
                                math.remainder(attitude.yaw - heading, 2.0 * math.pi))
        elif rows is not None:
            self._x_att[:, 0], self._x_att[:, 1] = rows[:, 1], rows[:, 0]
            self._x_att[:, 2] = wrap_angle(rows[:, 2] - heading)
        if attitude is not None:
            if not self._shared:
                if rows is None:
                    np.matmul(self._x_att[0, :2], self._weights, out=self._x_feed)
                else:
                    np.matmul(self._x_att[:, None, :2], self._weights,
                              out=self._x_feed[:, None, :])
            stride_factors(self._x_att[:, 2], self._yaw_weights, out=self._stride_target)
            self._feed_on = True
        elif self._feed_on:
            self._x_att[...] = 0.0
            self._x_feed[...] = 0.0
            self._stride_target[...] = 1.0
            self._feed_on = False
        # Yaw scales the thigh's oscillation: s·r·sin w, rate s·(ṙ·sin w + r·cos w·ẇ) +
        # ṡ·r·sin w. Without feedback s returns to 1 through the same filter.
        follow_stride(self._stride, self._stride_target,
                      self._preset.a / self._preset.step_length, dt)
        stride, stride_rate = self._stride[..., 0], self._stride[..., 1]
        thigh = self._x_pos[:, 0]
        self._x_amp_rate[:, 0] *= stride
        self._x_amp_rate[:, 0] += stride_rate * thigh
        self._x_shape_rate[:, 0] *= stride
        thigh *= stride

    def _attitude_rows(self, attitude: object) -> FloatArray:
        """Per-row attitude (batch, 3) [rad], checked before anything changes."""
        try:
            rows = np.asarray(attitude, dtype=float)
        except (TypeError, ValueError):
            rows = np.empty(0)
        if rows.shape != (self.batch, 3) or not np.all(np.isfinite(rows)):
            raise ValueError(f"attitude must be an Attitude or a finite ({self.batch}, 3) array "
                             f"of roll, pitch, yaw [rad], got {attitude!r}")
        return rows

    # ------------------------------------------------------------------ telemetry
    @property
    def gait(self) -> str:
        """Name of the preset in force."""
        return self._preset.name

    @property
    def phase(self) -> FloatArray:
        """Network phase per leg [rad] in [0, 2π), (batch, n_legs)."""
        return np.mod(self._cpg.phase, 2.0 * math.pi)

    @property
    def amplitude(self) -> FloatArray:
        """Thigh amplitude r per leg [CPG units], (batch, n_legs)."""
        return self._cpg.amplitude.copy()

    @property
    def offset(self) -> FloatArray:
        """Thigh offset c per leg [CPG units], (batch, n_legs)."""
        return self._cpg.offset.copy()

    @property
    def feed(self) -> FloatArray:
        """Additive vestibular feedback (pitch and roll) per leg [rad] of the last step
        (Eq. 12), (batch, n_legs)."""
        feed: FloatArray = np.matmul(self._x_att[:, None, :2], self._weights)[:, 0]
        return feed

    @property
    def yaw_error(self) -> FloatArray:
        """Yaw minus the commanded heading [rad], wrapped to [−π, π], of the last step with
        an attitude (0 without one), (batch,)."""
        out: FloatArray = self._x_att[:, 2].copy()
        return out

    @property
    def stride(self) -> FloatArray:
        """Yaw stride factor s_i per leg of the last step, in [−1, 1.2] (1: the gait's own
        stride; :mod:`controllers.feedback`), (batch, n_legs)."""
        out: FloatArray = self._stride[..., 0].copy()
        return out

    @property
    def support(self) -> npt.NDArray[np.bool_]:
        """True for legs in support (rising thigh signal; all legs once stopped)."""
        if self.is_stopped:
            return np.ones((self.batch, self._n), dtype=bool)
        mask: npt.NDArray[np.bool_] = self._cos > 0.0
        return mask

    @property
    def duty(self) -> float:
        """Current (filtered) duty factor β of Eq. 4."""
        return self._cpg.duty

    @property
    def is_stopped(self) -> bool:
        """Stop commanded and every amplitude has settled within 1e-4 of zero."""
        if self._walking:
            return False
        amps = self._cpg.amplitudes
        rates = self._cpg.amplitude_rates / (self._preset.a / self._preset.step_length)
        return bool(np.abs(amps).max() < _STOPPED and np.abs(rates).max() < _STOPPED)

    def stand_pose(self) -> FloatArray:
        """Joint targets [rad] of the stand pose, neutral + offsets, (n_joints,)."""
        x = np.zeros(self._x.shape[1])
        x[-1] = 1.0
        x[mapping.OFFSET * self._n: (mapping.OFFSET + 1) * self._n] = self._preset.offset
        return self._limits.clamp((x @ self._g)[: self._nj])

    # ------------------------------------------------------------------ replay
    def snapshot(self) -> LocomotionState:
        """Immutable state from which :meth:`restore` continues bit-exactly."""
        att, feed, cos_w = self._x_att.copy(), self._x_feed.copy(), self._cos.copy()
        stride, target = self._stride.copy(), self._stride_target.copy()
        for arr in (att, feed, cos_w, stride, target):
            arr.flags.writeable = False
        return LocomotionState(self._cpg.snapshot(), self._command, self._preset.name,
                               att, feed, stride, target, cos_w)

    def restore(self, state: LocomotionState) -> None:
        """Return to a :meth:`snapshot` taken from a Locomotion of the same layout."""
        if state.feed.shape != self._x_feed.shape or state.gait not in self._gaits:
            raise ValueError("snapshot does not fit this Locomotion (layout, batch or gaits)")
        self._cpg.restore(state.cpg)
        self._command = state.command
        self._walking = state.command.walking if state.command is not None else False
        self._preset = self._gaits[state.gait]
        self._use_gains(self._preset)
        self._x_att[...] = state.attitude
        self._x_feed[...] = state.feed
        self._feed_on = bool(np.any(state.attitude))
        self._stride[...] = state.stride
        self._stride_target[...] = state.stride_target
        self._cos[...] = state.cos_w
