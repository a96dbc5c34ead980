"""Pose ramps for stand-up and rest: from where the joints are to where they should be.

A quintic (minimum-jerk) blend, so velocity and acceleration start and end at zero and
the stand-up never jumps, whatever pose the robot was left in.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class PoseRamp:
    """Blend from ``start`` to ``goal`` (joint radians) over ``duration`` seconds."""

    def __init__(self, start: FloatArray, goal: FloatArray, duration: float) -> None:
        if duration <= 0.0:
            raise ValueError(f"ramp duration must be positive, got {duration}")
        if start.shape != goal.shape:
            raise ValueError(f"start {start.shape} and goal {goal.shape} differ in shape")
        self._start = np.array(start, dtype=float)
        self._delta = np.asarray(goal, dtype=float) - self._start
        self._duration = duration
        self._elapsed = 0.0

    @property
    def done(self) -> bool:
        return self._elapsed >= self._duration

    def step(self, dt: float) -> FloatArray:
        """Advance by ``dt`` [s] and return the pose for the new time."""
        self._elapsed = min(self._elapsed + max(dt, 0.0), self._duration)
        u = self._elapsed / self._duration
        blend = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        pose: FloatArray = self._start + blend * self._delta
        return pose
