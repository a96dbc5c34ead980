"""Leg signals to joints: thigh–knee (Eq. 5), knee–ankle (Eq. 6) and joint scaling (§4).

Eq. 5, with the centred thigh signal θ_h = A_h·sin w (A_h the current amplitude state,
docs/design.md §3) and k₀ = A_k/A_h, reduces to a half-wave of the warped phase:

    θ_k = k₀·(1 + |θ_h|/A_h)·(A_h − |θ_h|) = A_k·(1 − sin²w) = A_k·cos²w   in swing,

and 0 in support. Swing (θ̇_h ≤ 0) is cos w ≤ 0, so θ_k = A_k·min(cos w, 0)²: A_k at
mid-swing (w = π), 0 with zero slope at lift-off and touchdown, continuous. Eq. 6 is
θ_a = (A_a/A_k)·θ_k = A_a·min(cos w, 0)². :func:`thigh_knee` and :func:`knee_ankle` are
the equations as printed; the locomotion pipeline computes the equal half-wave form.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from controllers.layout import RobotLayout

FloatArray = npt.NDArray[np.float64]

# Blocks of the leg-signal vector X that :func:`joint_matrix` reads (n_legs values each):
# amplitude × shape for the position (thigh r·sin w, knee A_k·h, ankle A_a·h), the thigh
# offset c, amplitude rate × shape (ṙ·sin w, Ȧ_k·h, Ȧ_a·h), amplitude × shape rate
# (r·cos w·ẇ, A_k·h', A_a·h' with h' = −ḣ/2), the offset rate ċ, and the feedback angle
# per leg; then pitch, roll, yaw error (carried, weightless: yaw scales the POS, AMP_RATE
# and SHAPE_RATE thigh entries instead) and a constant 1.
POS, OFFSET, AMP_RATE, SHAPE_RATE, OFFSET_RATE, FEED = 0, 3, 4, 7, 10, 11
BLOCKS = 12
ROLES = ("thigh", "knee", "ankle")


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


def joint_matrix(layout: RobotLayout, weights: FloatArray | None = None) -> FloatArray:
    """Matrix G with ``[q | q̇] = X·G`` for the leg-signal vector X (joint scaling, §4).

    X is laid out as the block constants above say, length 12·n_legs + 4. Joint j of
    role ρ on leg i gets q_j = neutral_j + direction_j·(scale_j·s_ρ,i + f_i) for the thigh
    and the knee, where f_i is the feedback angle (Eq. 11; Eq. 13: the knee counter-
    rotates by it, positive = lift), without f for the ankle, and q_j = neutral_j for a
    hip; q̇_j = direction_j·scale_j·ṡ_ρ,i. f_i comes from the FEED block, or, when
    ``weights`` (2, n_legs) are given (feedback gains shared by every batch row), as
    Σ_k weights[k, i]·X[pitch, roll][k] straight from the attitude (the yaw error in X
    has no row here: yaw acts on the stride, :mod:`controllers.feedback`). G is
    (12·n_legs + 4, 2·n_joints).
    """
    n, joints = len(layout.legs), layout.joints
    nj = len(joints)
    g = np.zeros((BLOCKS * n + 4, 2 * nj))
    for j, joint in enumerate(joints):
        g[-1, j] = joint.neutral
        if joint.role == "hip":
            continue
        leg = layout.leg_index(joint.leg)
        role = ROLES.index(joint.role)
        ds = joint.direction * joint.scale
        g[(POS + role) * n + leg, j] = ds
        g[(AMP_RATE + role) * n + leg, nj + j] = ds
        g[(SHAPE_RATE + role) * n + leg, nj + j] = ds if role == 0 else -2.0 * ds
        if role == 0:
            g[OFFSET * n + leg, j] = ds
            g[OFFSET_RATE * n + leg, nj + j] = ds
        if role < 2:
            g[FEED * n + leg, j] = joint.direction
            if weights is not None:
                g[BLOCKS * n: BLOCKS * n + 2, j] = joint.direction * weights[:, leg]
    return g
