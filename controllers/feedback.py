"""Vestibular sensory feedback of the RG-CPG (§4.1, Eq. 11–13).

    feed_i = σ_p(leg)·k_p·θ_pitch + σ_r(leg)·k_r·θ_roll + σ_y(leg)·k_y·θ_yaw      (Eq. 12)

with σ_p = −1 front, +1 rear, 0 middle; σ_r = +1 left, −1 right; σ_y = −1 left, +1 right.
The paper defines the signs for the quadruped; the same rule by leg position extends them
to the hexapod (docs/design.md §3). θ_yaw is the yaw error against the commanded heading, wrapped
to (−π, π], so a heading command steers through the same term.

Angles are body attitude in the REP-103 sense (x forward, y left, z up; Z-Y-X Euler):
pitch > 0 is nose down, which matches the paper (upslope: "the pitch angle decreases",
§5.3). On an upslope front thighs therefore move positive (backward, the leg flexes) and
rear thighs negative, as §4.1 describes.

Units: feed_i is in joint radians of the thigh (rad per rad of attitude). Eq. 11 adds it
to x_i in CPG units, but the paper's simulation units are not stated; radians keep the
gains of Table IV meaningful whatever a joint's CPG scale. The knee counter-rotates by the
same angle (Eq. 13), which in the signal space of :mod:`controllers.layout` (knee positive
= lift) is +feed_i on the knee signal.

Yaw acts on the stride, not as an offset. The yaw term u_i = σ_y(leg)·k_y·θ_yaw of Eq. 12
scales leg i's thigh oscillation:

    x_i = c_i + s_i·r_i·sin w_i + feed_i(pitch, roll),
    s_i = 1 − clip(u_i, 0, 2) + 0.2·clip(−u_i − 1, 0, 1)

so a leg whose u_i is positive shortens its stride (s_i = 0 at u_i = 1: it steps in place,
−1 at u_i ≥ 2: a full stride backward) and the robot turns towards that side, like a
tracked vehicle. With θ_yaw > 0 (turned left of the heading) the right legs (σ_y = +1)
shorten and the robot turns right, so k_y > 0 steers towards the heading; the turn rate
is ≈ u·v/W (v the walking speed, W the track width between the feet of the two sides),
which makes the heading a first-order loop of time constant W/(k_y·v). Once the turning
side steps in place or backward (its u beyond 1, so the other side's u_i below −1), the
other side lengthens its strides too, by up to a fifth (s_i = 1.2 at u_i ≤ −2): a turn
that shortening alone can make no faster. Why: the quadruped's walk skid-steers a long,
narrow footprint, and with strides only shortened it turned 0.5 rad in 10.45 s, short of
the 10 s it should; with the stretch it takes 9.42 s (`gaitd bench heading`, MuJoCo twin;
a stretch capped at 1.1 gave 9.60 s, at 1.25–1.5 9.43–9.50 s, measured with the form that
did not wait, below). The stretch waits for a stopped side because a
stretch for every small correction (s_i = 1 + 0.2·clip(−u_i, 0, 1)) made the trot, whose
k_y of 16 saturates at 0.0125 rad of error, roll over on the slope device, and took the
re-stabilisation after walk → trot from 0.97 s to 6.1 s.

Why not an offset: an additive thigh offset of opposite sign on the two sides rotates
each foot's stroke about its own mount. That twists the body against its stance feet by a
fixed angle (a proportional spring, no turn rate; on the hexapod the legs' strokes then
also point sideways and the robot crabs) and, through Eq. 13, tilts the knees; in the
MuJoCo twin the offset form turned the quadruped's walk away from a 0.5 rad heading
(−0.25 rad after 10 s with Table IV's k_y = 0.16) and never produced a sustained turn.
This holds for the hexapod, whose thigh is a yaw joint (docs/design.md §3), and the quadruped
alike, so both use the stride form; the knee does not counter-rotate for yaw.

Smoothness: s_i follows its target 1 − clip(u_i, 0, 2) through the critically damped
filter of Eq. 1 at the preset's amplitude rate a (:func:`follow_stride`), so a heading
step or an IMU that goes stale mid-turn changes the strides as smoothly as an amplitude
command does, never in a jump.

Bound: −1 ≤ s_i ≤ 1.2 by construction, so whatever the heading command or the yaw error,
the thigh moves within c ± 1.2·r, a fifth beyond the excursion the gait commands without
feedback, and a heading step can never drive a joint to its limits: every shipped gait's
c ± 1.2·r lies inside its joints' limits (a test checks it; the service's clamp is not
relied on).
Wrap-around: θ_yaw is (yaw − heading) wrapped to [−π, π], so the robot always turns the
short way and the error never jumps by 2π.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controllers.exact import critically_damped
from controllers.layout import LegSpec

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Attitude:
    """Body attitude [rad] from the IMU (module docstring for the conventions)."""

    roll: float
    pitch: float
    yaw: float

    def __post_init__(self) -> None:
        for name in ("roll", "pitch", "yaw"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"Attitude: {name} must be a finite number [rad], got {value!r}")


@dataclass(frozen=True)
class FeedbackGains:
    """k_p, k_r [rad per rad] and k_y [stride fraction per rad] of Eq. 12 (module
    docstring): floats, or arrays of shape (batch,) so that a whole differential-evolution
    population runs in one step with its own gains."""

    kp: float | FloatArray
    kr: float | FloatArray
    ky: float | FloatArray

    def __post_init__(self) -> None:
        for name in ("kp", "kr", "ky"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim > 1 or not np.all(np.isfinite(value)):
                raise ValueError(f"FeedbackGains: {name} must be a finite float or a (batch,) "
                                 f"array, got {getattr(self, name)!r}")

    def _row(self, name: str, batch: int) -> FloatArray:
        value = np.asarray(getattr(self, name), dtype=float)
        if value.ndim == 1 and value.shape != (batch,):
            raise ValueError(f"FeedbackGains: {name} has shape {value.shape}, "
                             f"expected ({batch},) or a float")
        return value.reshape(-1, 1)

    def matrix(self, signs: FloatArray, batch: int) -> FloatArray:
        """Per-individual weights of the additive feed (batch, 2, n): rows pitch, roll."""
        out = np.empty((batch, 2, signs.shape[1]))
        for row, name in enumerate(("kp", "kr")):
            out[:, row, :] = self._row(name, batch) * signs[row]
        return out

    def yaw_weights(self, signs: FloatArray, batch: int) -> FloatArray:
        """σ_y(leg)·k_y per individual and leg (batch, n): the stride term's weights."""
        out: FloatArray = np.broadcast_to(self._row("ky", batch) * signs[2],
                                          (batch, signs.shape[1])).copy()
        return out


MAX_STRIDE_CUT = 2.0  # u_i beyond which a leg's stride is a full stride backward
MAX_STRIDE_STRETCH = 0.2  # the most a leg's stride lengthens (at u_i ≤ −2): s_i ≤ 1.2
STRIDE_RANGE = (-1.0, 1.0 + MAX_STRIDE_STRETCH)  # the bounds of s_i
_SETTLED = 1e-12  # a stride factor this close to its target, and this still, is there


def stride_factors(yaw_error: FloatArray, weights: FloatArray,
                   out: FloatArray | None = None) -> FloatArray:
    """s_i = 1 − clip(u, 0, 2) + 0.2·clip(−u − 1, 0, 1) with u = σ_y·k_y·θ_yaw, per leg
    (module docstring), in [−1, 1.2].

    ``yaw_error`` (batch,) [rad], already wrapped to [−π, π]; ``weights`` (batch, n) from
    :meth:`FeedbackGains.yaw_weights`. Returns (batch, n), into ``out`` if given.
    """
    u = np.multiply(weights, yaw_error[:, None], out=out)
    stretch = MAX_STRIDE_STRETCH * np.clip(-u - 1.0, 0.0, 1.0)
    np.clip(u, 0.0, MAX_STRIDE_CUT, out=u)
    np.subtract(1.0, u, out=u)
    u += stretch
    return u


def follow_stride(state: FloatArray, target: FloatArray, rate: float, dt: float) -> None:
    """Advance the stride factors ``state`` (batch, n, 2: s and ṡ [1/s]) in place by ``dt``
    [s] towards ``target`` (batch, n) through Eq. 1's critically damped filter of ``rate``
    [1/s], the filter every amplitude command passes (module docstring): a step of the
    target from 1 to −1 moves the thigh no faster than an amplitude command from 0 to 2.
    ``target`` must lie in :data:`STRIDE_RANGE`; s stays there (clamped, ṡ zeroed, where
    the filter would overshoot)."""
    m00, m01, m10, m11 = critically_damped(rate, dt)
    err = state[..., 0] - target
    slope = state[..., 1]
    err, slope = m00 * err + m01 * slope, m10 * err + m11 * slope
    settled = (np.abs(err) < _SETTLED) & (np.abs(slope) < _SETTLED * rate)
    value = np.where(settled, target, target + err)
    # A target that reverses while s is moving can make the filter overshoot: hold the
    # bounds exactly.
    low, high = STRIDE_RANGE
    outside = (value < low) | (value > high)
    state[..., 0] = np.clip(value, low, high)
    state[..., 1] = np.where(settled | outside, 0.0, slope)


def wrap_angle(angle: FloatArray) -> FloatArray:
    """``angle`` [rad] wrapped to [−π, π] (elementwise; ±π both stay)."""
    out: FloatArray = angle - 2.0 * math.pi * np.round(angle / (2.0 * math.pi))
    return out


def leg_signs(legs: tuple[LegSpec, ...]) -> FloatArray:
    """σ_p, σ_r, σ_y of Eq. 12 per leg, shape (3, n_legs)."""
    pitch = {"front": -1.0, "middle": 0.0, "rear": 1.0}
    roll = {"left": 1.0, "right": -1.0}
    return np.array([
        [pitch[leg.position] for leg in legs],
        [roll[leg.side] for leg in legs],
        [-roll[leg.side] for leg in legs],
    ])
