"""Mounting rotation: turn the attitude a sensor reports into the attitude of the body.

Frames: the body is x forward, y left, z up (the plant's and the controller's
convention); attitudes are right-handed Z-Y-X Euler angles (roll about x, pitch about y,
yaw about z, applied yaw first), so pitch > 0 is nose down. Both IMU protocols report
their own sensor frame against a z-up world in exactly this parametrisation.

The mounting is the sensor's orientation on the body, ``R_bs`` (columns: the sensor axes
in body coordinates), given as Z-Y-X angles (roll, pitch, yaw) [rad] or as a 3×3
rotation matrix. With ``R_ws`` the reported sensor attitude, the body attitude is
``R_wb = R_ws · R_bsᵀ``. The angles are composed as rotations, never subtracted:
subtracting is only right when both rotations turn about one and the same axis.

Examples: a board turned 90° to the left on the body is ``(0, 0, π/2)``; a board mounted
upside down with its x axis still forward is ``(π, 0, 0)``.

Matrices here are row-major tuples of plain floats: the reader converts one attitude per
tick, and at that size pure Python beats numpy's per-call overhead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from drivers.imu.protocol import Euler

Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
MountingSpec = Sequence[float] | Sequence[Sequence[float]] | npt.NDArray[np.float64]

_ORTHONORMAL_TOLERANCE = 1e-6


def rotation(roll: float, pitch: float, yaw: float) -> Matrix:
    """``Rz(yaw) · Ry(pitch) · Rx(roll)`` for angles in radians."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def euler(m: Matrix) -> Euler:
    """Z-Y-X angles (roll, pitch, yaw) [rad] of a rotation matrix.

    Roll and yaw are in (−π, π], pitch in [−π/2, π/2]. At pitch ±π/2 only roll ∓ yaw is
    defined; roll is then reported as 0 and the whole rotation goes into yaw.

    Yaw comes first, then roll and pitch from ``Rz(−yaw)·m = Ry(pitch)·Rx(roll)``, whose
    entries are of order one: unlike ``asin(−m₂₀)`` and ``atan2(m₂₁, m₂₂)``, this keeps the
    angles exact to rounding however close the pitch is to ±π/2.
    """
    if m[0][0] == 0.0 and m[1][0] == 0.0:  # pitch exactly ±π/2
        return (0.0, math.copysign(math.pi / 2, -m[2][0]), math.atan2(-m[0][1], m[1][1]))
    yaw = math.atan2(m[1][0], m[0][0])
    cy, sy = math.cos(yaw), math.sin(yaw)
    cos_pitch = cy * m[0][0] + sy * m[1][0]
    roll = math.atan2(sy * m[0][2] - cy * m[1][2], cy * m[1][1] - sy * m[0][1])
    return (roll, math.atan2(-m[2][0], cos_pitch), yaw)


def multiply(a: Matrix, b: Matrix) -> Matrix:
    """The matrix product ``a · b``."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return (
        (a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21,
         a00 * b02 + a01 * b12 + a02 * b22),
        (a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21,
         a10 * b02 + a11 * b12 + a12 * b22),
        (a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21,
         a20 * b02 + a21 * b12 + a22 * b22),
    )  # fmt: skip


def transpose(m: Matrix) -> Matrix:
    """The transpose (for a rotation: the inverse) of ``m``."""
    return (
        (m[0][0], m[1][0], m[2][0]),
        (m[0][1], m[1][1], m[2][1]),
        (m[0][2], m[1][2], m[2][2]),
    )


def apply(m: Matrix, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """The vector ``m · v``."""
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )


def mounting_matrix(spec: MountingSpec) -> Matrix:
    """``R_bs`` from (roll, pitch, yaw) [rad] or a 3×3 rotation matrix; ValueError if neither."""
    try:
        array = np.asarray(spec, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"mounting must be (roll, pitch, yaw) in rad or a 3x3 rotation matrix, got {spec!r}"
        ) from err
    if not np.all(np.isfinite(array)):
        raise ValueError(f"mounting {spec!r} has non-finite entries")
    if array.shape == (3,):
        return rotation(float(array[0]), float(array[1]), float(array[2]))
    if array.shape != (3, 3):
        raise ValueError(
            "mounting must be (roll, pitch, yaw) in rad or a 3x3 rotation matrix, "
            f"got an array of shape {array.shape}"
        )
    error = float(np.max(np.abs(array @ array.T - np.eye(3))))
    if error > _ORTHONORMAL_TOLERANCE:
        raise ValueError(
            f"mounting matrix is not orthonormal (|M·Mᵀ − I| = {error:.3g}); "
            "give the sensor axes in body coordinates as its columns"
        )
    if np.linalg.det(array) < 0:
        raise ValueError("mounting matrix is a reflection (det = −1), not a rotation")
    r = [[float(x) for x in row] for row in array]
    return ((r[0][0], r[0][1], r[0][2]), (r[1][0], r[1][1], r[1][2]), (r[2][0], r[2][1], r[2][2]))


class Mounting:
    """A validated mounting: converts attitudes between the sensor and the body."""

    def __init__(self, spec: MountingSpec) -> None:
        self.matrix = mounting_matrix(spec)
        self._inverse = transpose(self.matrix)

    def body_attitude(self, roll: float, pitch: float, yaw: float) -> Euler:
        """Body attitude [rad] from the sensor attitude [rad] the IMU reports."""
        return euler(multiply(rotation(roll, pitch, yaw), self._inverse))

    def sensor_attitude(self, roll: float, pitch: float, yaw: float) -> Euler:
        """Sensor attitude [rad] an IMU mounted so would report for a body attitude [rad]."""
        return euler(multiply(rotation(roll, pitch, yaw), self.matrix))
