"""Vestibular sensory feedback of the RG-CPG (§4.1, Eq. 11–13).

    feed_i = σ_p(leg)·k_p·θ_pitch + σ_r(leg)·k_r·θ_roll + σ_y(leg)·k_y·θ_yaw      (Eq. 12)

with σ_p = −1 front, +1 rear, 0 middle; σ_r = +1 left, −1 right; σ_y = −1 left, +1 right.
The paper defines the signs for the quadruped; the same rule by leg position extends them
to the hexapod (DESIGN §3). θ_yaw is the yaw error against the commanded heading, wrapped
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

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
    """k_p, k_r, k_y of Eq. 12 [rad per rad]: floats, or arrays of shape (batch,) so that a
    whole differential-evolution population runs in one step with its own gains."""

    kp: float | FloatArray
    kr: float | FloatArray
    ky: float | FloatArray

    def __post_init__(self) -> None:
        for name in ("kp", "kr", "ky"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim > 1 or not np.all(np.isfinite(value)):
                raise ValueError(f"FeedbackGains: {name} must be a finite float or a (batch,) "
                                 f"array, got {getattr(self, name)!r}")

    def matrix(self, signs: FloatArray, batch: int) -> FloatArray:
        """Per-individual weights (batch, 3, n): row order pitch, roll, yaw."""
        out = np.empty((batch, 3, signs.shape[1]))
        for row, name in enumerate(("kp", "kr", "ky")):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim == 1 and value.shape != (batch,):
                raise ValueError(f"FeedbackGains: {name} has shape {value.shape}, "
                                 f"expected ({batch},) or a float")
            out[:, row, :] = value.reshape(-1, 1) * signs[row]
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
