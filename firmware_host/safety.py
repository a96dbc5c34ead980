"""The safety stage after the controller (docs/design.md §2 step 4, §6).

No command sequence, configuration or input may make a joint target leave its limits or
become NaN. This stage is the last word on that: whatever the controller or a ramp
produced, the targets it returns are finite, inside ``[lower, upper]`` and no farther from
the previous target than ``max_speed · dt``.

It owns the velocity feed-forward too (MIT motors take one beside the position): a
feed-forward that disagreed with a position this stage changed would drive the joint
where the safety stage said it must not go. So the velocity is zero wherever the position
was replaced, clamped or slew-limited, zero where it points out of a limit the target
sits on, finite, and never faster than ``max_speed``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from controllers.layout import JointLimits

FloatArray = npt.NDArray[np.float64]


class SafeTargets(NamedTuple):
    """What the write stage may send: positions [rad] and velocity feed-forward [rad/s]."""

    position: FloatArray
    velocity: FloatArray


class SafetyStage:
    """NaN guard, joint-limit clamp and per-joint slew limit, in that order, for positions
    and the velocity feed-forward that goes with them.

    Arrays are per joint, shape ``(n_joints,)``, in joint radians (velocities rad/s).
    ``limits`` is the robot's one :class:`~controllers.layout.JointLimits`, the same the
    controller clamps to (docs/design.md §2 says where limits are enforced and why).
    """

    def __init__(self, limits: JointLimits, initial: FloatArray) -> None:
        self.limits = limits
        self._lower, self._upper, self._max_speed = limits.lower, limits.upper, limits.max_speed
        self._last = limits.clamp(np.nan_to_num(initial, nan=0.0))
        self.nan_replaced = 0  # targets the NaN guard had to replace (since start)
        self.clamped = 0  # targets clipped to a joint limit
        self.slew_limited = 0  # targets held back by the slew limit
        self.velocity_zeroed = 0  # feed-forwards zeroed (bad, or their position was changed)

    @property
    def last(self) -> FloatArray:
        """The targets most recently let through (a copy)."""
        return self._last.copy()

    def reset(self, position: FloatArray) -> None:
        """Restart from measured positions (after init or an estop clear); NaN keeps the old."""
        fresh = np.where(np.isfinite(position), position, self._last)
        self._last = self.limits.clamp(fresh)

    def apply(self, target: FloatArray, velocity: FloatArray, dt: float) -> SafeTargets:
        """Safe targets and feed-forward for this tick; ``dt`` is the real elapsed time [s]."""
        target = np.asarray(target, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        bad = ~np.isfinite(target)
        if bad.any():
            self.nan_replaced += int(bad.sum())
            target = np.where(bad, self._last, target)
        clipped = self.limits.clamp(target)
        was_clamped = clipped != target
        self.clamped += int(np.count_nonzero(was_clamped))
        # A gap longer than a minute lets any joint go anywhere anyway; the cap keeps the
        # product finite for absurd dt.
        step = self._max_speed * (min(dt, 60.0) if math.isfinite(dt) and dt > 0.0 else 0.0)
        limited = np.clip(clipped, self._last - step, self._last + step)
        was_limited = limited != clipped
        self.slew_limited += int(np.count_nonzero(was_limited))
        self._last = limited
        outward = ((limited >= self._upper) & (velocity > 0.0)) | (
            (limited <= self._lower) & (velocity < 0.0)
        )
        zero = bad | was_clamped | was_limited | outward | ~np.isfinite(velocity)
        self.velocity_zeroed += int(np.count_nonzero(zero & (velocity != 0.0)))
        speed = np.clip(np.where(zero, 0.0, velocity), -self._max_speed, self._max_speed)
        return SafeTargets(limited.copy(), speed)
