"""Exact stepping of linear time-invariant systems ż = A·z + B·u with u held constant.

Between parameter changes the whole GD-CPG network (Eq. 1–3) is such a system (docs/design.md §3,
"Exact stepping"), so one step of any length is ``z ← E·z + F·u`` with
``[[E, F], [0, I]] = exp([[A, B], [0, 0]]·dt)``. The matrix exponential is the
scaling-and-squaring Padé(13) method of Higham (SIAM J. Matrix Anal. Appl. 26, 2005),
written here in numpy because ``controllers/`` imports numpy only.

:class:`Stepper` caches propagators for a grid of tick lengths. A real clock hands the
service a different dt every tick, so dt on the grid uses its cached propagator directly,
and any other dt the propagator of the nearest grid point followed by the Taylor series of
e^{Aδ} over the remainder δ, cut where its remainder bound (ν|δ|)^{K+1}/(K+1)! (ν the
1-norm of [A, B]) falls below 1e-17. The grid's spacing is twice the largest |δ| a
12th-order series covers within that bound, 1.4e-3 time units (70 µs at the 0.05 s step)
for the GD-CPG's rates. It is that coarse because a propagator costs a matrix exponential
(1.6 ms for the quadruped's network on the development VM, against 0.05 ms for a cached
step): the loop's jitter spread dt over hundreds of points of the earlier 1e-5-unit grid,
so nearly every tick computed one, most of the service's CPU time. The cache keeps the
most recently used propagators. The result depends on dt alone, never on what is cached,
so a replay of the same dt sequence is bit-exact.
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

_MAX_ORDER = 12  # the highest Taylor order; its reach sets the grid (module docstring)
_TAYLOR_TOL = 1e-17
_EXPONENTS = np.arange(_MAX_ORDER + 2, dtype=float)
_INV_FACTORIAL = np.array([1.0 / math.factorial(k) for k in range(_MAX_ORDER + 2)])
_CACHE_SIZE = 64


def rowwise(x: FloatArray, m: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """``x @ m`` for a (batch, k) ``x``, one row at a time, into ``out`` if given.

    A single product over the batch lets the BLAS kernel round a row differently by where
    its SIMD blocks fall, so identical rows (two DE individuals with the same gains, or
    one individual and the service's B = 1) could differ in the last bit. Row by row,
    every row's result is the same whatever the batch and its place in it.
    """
    if out is None:
        result: FloatArray = np.matmul(x[:, None, :], m)[:, 0]
        return result
    np.matmul(x[:, None, :], m, out=out[:, None, :])
    return out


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
    p, q = v + u, v - u
    result = np.linalg.solve(q, p)
    # One step of iterative refinement: the solve's rounding depends on the CPU's LAPACK
    # kernels (AVX2 ones left 1e-14 at a norm of 8 against the closed form of
    # critically_damped; refined, 2e-16), and the squarings amplify it.
    result = result + np.linalg.solve(q, p - q @ result)
    for _ in range(squarings):
        result = result @ result
    out: FloatArray = np.asarray(result, dtype=np.float64)
    return out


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


class Stepper:
    """Steps ż = a·z + b·u exactly; the caller keeps ``[u | z]`` and receives ``[z | ż]``.

    ``a`` is (d, d), ``b`` is (d, m). :meth:`advance` maps a (batch, m + d) array
    ``[u | z(t)]`` to ``out`` = (batch, 2d) ``[z(t+dt) | ż(t+dt)]`` in one matrix product
    (plus the Taylor remainder for off-grid dt, module docstring).
    """

    def __init__(self, a: FloatArray, b: FloatArray) -> None:
        self._a, self._b = a, b
        d = a.shape[0]
        self._d = d
        self._props: dict[int, FloatArray] = {}
        powers = [np.eye(d)]  # ż·(Aᵀ)^j, j = 0 … _MAX_ORDER, side by side
        for _ in range(_MAX_ORDER):
            powers.append(powers[-1] @ a.T)
        self._powers = np.concatenate(powers, axis=1)
        norm = float(np.abs(np.concatenate([a, b], axis=1)).sum(axis=0).max())
        # Largest |δ| for which order K leaves a remainder bound ≤ the tolerance.
        self._reach = [(_TAYLOR_TOL * math.factorial(k + 1)) ** (1.0 / (k + 1))
                       / max(norm, 1e-300) for k in range(1, _MAX_ORDER + 1)]
        # Grid points per time unit: no dt is further than the reach of _MAX_ORDER from one.
        self._grid_per_unit = 1.0 / (2.0 * self._reach[-1])

    def derivative(self, u: FloatArray, z: FloatArray) -> FloatArray:
        """ż = a·z + b·u for (batch, d) ``z`` and (batch, m) ``u``."""
        rate: FloatArray = rowwise(z, self._a.T) + rowwise(u, self._b.T)
        return rate

    def advance(self, uz: FloatArray, out: FloatArray, dt: float) -> None:
        """``out`` ← [z(t+dt) | ż(t+dt)] from ``uz`` = [u | z(t)]; dt ≥ 0 finite."""
        grid = round(dt * self._grid_per_unit)
        base = grid / self._grid_per_unit
        prop = self._props.pop(grid, None)
        if prop is None:
            prop = self._propagator(base)
            if len(self._props) >= _CACHE_SIZE:
                self._props.pop(next(iter(self._props)))  # the least recently used
        self._props[grid] = prop  # now the most recently used
        rowwise(uz, prop, out)
        if dt != base:
            self._taylor(out, dt - base)

    def _propagator(self, base: float) -> FloatArray:
        """[u | z] → [z(t+dt) | ż(t+dt)] for dt = ``base``, as one matrix."""
        e, f = discretize(self._a, self._b, base)
        return np.concatenate([
            np.concatenate([f.T, (self._a @ f + self._b).T], axis=1),
            np.concatenate([e.T, (self._a @ e).T], axis=1),
        ])

    def _taylor(self, buf: FloatArray, delta: float) -> None:
        """Advance ``buf`` = [z | ż] by a small ``delta``: z += Σ δᵏ/k!·A^{k−1}·ż."""
        d, reach = self._d, abs(delta)
        order = next((k for k, limit in enumerate(self._reach, start=1) if reach <= limit),
                     _MAX_ORDER)
        derivs = rowwise(buf[:, d:], self._powers[:, : (order + 1) * d]).reshape(
            buf.shape[0], order + 1, d)
        powers = delta ** _EXPONENTS[: order + 2] * _INV_FACTORIAL[: order + 2]
        # z(t+δ) − z = Σ_j δ^{j+1}/(j+1)!·A^j ż;   ż(t+δ) = Σ_j δ^j/j!·A^j ż.
        buf[:, :d] += powers[1:] @ derivs
        buf[:, d:] = powers[:-1] @ derivs
