"""Exact stepping of linear time-invariant systems ż = A·z + B·u with u held constant.

Between parameter changes the whole GD-CPG network (Eq. 1–3) is such a system (DESIGN §3,
"Exact stepping"), so one step of any length is ``z ← E·z + F·u`` with
``[[E, F], [0, I]] = exp([[A, B], [0, 0]]·dt)``. The matrix exponential is the
scaling-and-squaring Padé(13) method of Higham (SIAM J. Matrix Anal. Appl. 26, 2005),
written here in numpy because ``controllers/`` imports numpy only.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Padé(13) coefficients and the 1-norm bound θ₁₃ below which it is accurate to unit
# roundoff (Higham 2005, Table 2.3).
_PADE13 = (
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
    40840800.0, 960960.0, 16380.0, 182.0, 1.0,
)
_THETA13 = 5.371920351148152


def expm(matrix: FloatArray) -> FloatArray:
    """Matrix exponential of a square float matrix (Padé 13, scaling and squaring)."""
    a = np.asarray(matrix, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("expm needs a finite matrix")
    norm = float(np.abs(a).sum(axis=0).max())
    squarings = max(0, math.ceil(math.log2(norm / _THETA13))) if norm > 0.0 else 0
    a = a / (2.0**squarings)
    b = _PADE13
    ident = np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a2 @ a4
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
             + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * ident)
    v = (a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2)
         + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * ident)
    result: FloatArray = np.asarray(np.linalg.solve(v - u, v + u), dtype=np.float64)
    for _ in range(squarings):
        result = np.dot(result, result)
    return result


def discretize(a: FloatArray, b: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """``(E, F)`` with ``z(t+dt) = E·z(t) + F·u`` for ``ż = a·z + b·u``, u constant.

    ``a`` is (d, d), ``b`` is (d, m); ``dt`` in the time unit of ``a``'s rates.
    """
    d, m = b.shape
    block = np.zeros((d + m, d + m))
    block[:d, :d] = a * dt
    block[:d, d:] = b * dt
    full = expm(block)
    return full[:d, :d].copy(), full[:d, d:].copy()


def critically_damped(rate: float, dt: float) -> tuple[float, float, float, float]:
    """Transition coefficients of ẍ = rate·(rate/4·(X − x) − ẋ) over ``dt`` (Eq. 1 form).

    Returns ``(m00, m01, m10, m11)`` with, for e = x − X held target X,
    ``e' = m00·e + m01·ẋ`` and ``ẋ' = m10·e + m11·ẋ`` (double pole at −rate/2).
    """
    lam = 0.5 * rate
    decay = math.exp(-lam * dt)
    return (
        decay * (1.0 + lam * dt),
        decay * dt,
        -decay * lam * lam * dt,
        decay * (1.0 - lam * dt),
    )
