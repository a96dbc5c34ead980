"""Leg signals to joints: thigh–knee (Eq. 5), knee–ankle (Eq. 6) and joint scaling (§4).

Eq. 5, with the centred thigh signal θ_h = A_h·sin w (A_h the current amplitude state,
DESIGN §3) and k₀ = A_k/A_h, reduces to a half-wave of the warped phase:

    θ_k = k₀·(1 + |θ_h|/A_h)·(A_h − |θ_h|) = A_k·(1 − sin²w) = A_k·cos²w   in swing,

and 0 in support. Swing (θ̇_h ≤ 0) is cos w ≤ 0, so θ_k = A_k·min(cos w, 0)²: A_k at
mid-swing (w = π), 0 with zero slope at lift-off and touchdown, continuous. Eq. 6 is
θ_a = (A_a/A_k)·θ_k = A_a·min(cos w, 0)². :func:`thigh_knee` and :func:`knee_ankle` are
the equations as printed; the pipeline uses :func:`half_wave`, which equals them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from controllers.layout import RobotLayout

FloatArray = npt.NDArray[np.float64]

# Rows of the leg-signal vector the joint matrix reads, each a block of n_legs values.
THIGH, KNEE, ANKLE, FEED, THIGH_RATE, KNEE_RATE, ANKLE_RATE = range(7)
SIGNAL_ROWS = 7


def thigh_knee(theta_h: FloatArray, theta_h_rate: FloatArray, A_h: FloatArray,
               A_k: FloatArray) -> FloatArray:
    """Eq. 5 as printed: knee signal from the centred thigh signal and its rate.

    ``theta_h`` and amplitudes in the same unit; ``theta_h_rate`` only its sign matters.
    """
    abs_h = np.abs(theta_h)
    gain = (A_k / A_h) * (1.0 + abs_h / A_h)
    knee: FloatArray = np.where(theta_h_rate <= 0.0, gain * (A_h - abs_h), 0.0)
    return knee


def knee_ankle(theta_k: FloatArray, A_k: FloatArray, A_a: FloatArray) -> FloatArray:
    """Eq. 6: ankle signal θ_a = (A_a / A_k)·θ_k."""
    ankle: FloatArray = (A_a / A_k) * theta_k
    return ankle


def half_wave(cos_w: FloatArray) -> FloatArray:
    """min(cos w, 0)²: Eq. 5 per unit knee amplitude (module docstring)."""
    low = np.minimum(cos_w, 0.0)
    wave: FloatArray = low * low
    return wave


def joint_matrix(layout: RobotLayout) -> FloatArray:
    """Matrix G with ``[q | q̇] = X·G`` for the leg-signal vector X (joint scaling, §4).

    X holds, per block of n_legs values, the thigh, knee and ankle signals [CPG units],
    the feedback angle feed [rad], the three signal rates [CPG units/s], then a constant
    1. Joint j of role ρ on leg i gets q_j = neutral_j + direction_j·(scale_j·X[ρ, i]
    + feed_i) for thigh and knee (Eq. 11, 13: the knee counter-rotates by the feedback
    angle, positive = lift), without feed for the ankle, and q_j = neutral_j for a hip;
    q̇_j = direction_j·scale_j·Ẋ[ρ, i]. G is (7·n_legs + 1, 2·n_joints).
    """
    n, joints = len(layout.legs), layout.joints
    nj = len(joints)
    g = np.zeros((SIGNAL_ROWS * n + 1, 2 * nj))
    rows = {"thigh": (THIGH, THIGH_RATE), "knee": (KNEE, KNEE_RATE),
            "ankle": (ANKLE, ANKLE_RATE)}
    for j, joint in enumerate(joints):
        g[-1, j] = joint.neutral
        if joint.role == "hip":
            continue
        leg = layout.leg_index(joint.leg)
        pos, rate = rows[joint.role]
        g[pos * n + leg, j] = joint.direction * joint.scale
        g[rate * n + leg, nj + j] = joint.direction * joint.scale
        if joint.role in ("thigh", "knee"):
            g[FEED * n + leg, j] = joint.direction
    return g
