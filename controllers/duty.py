"""BI-GD-CPG (Eq. 4) as a duty warp of the uniformly advancing network phase (docs/design.md §3).

The paper fits the rising (support) half of the thigh signal with one sine of frequency
ω_q and the falling (swing) half with another, ω_p. Here the network phase φ keeps
advancing uniformly and the output uses a warped phase w(φ, β) that spends the fraction
β = ω_p / (ω_p + ω_q) of each cycle on the rising half w ∈ [−π/2, π/2) and 1 − β on the
falling half w ∈ [π/2, 3π/2). Touchdown is w = −π/2, i.e. φ ≡ −π/2. With
ψ = (φ + π/2) mod 2π:

    support  ψ <  2πβ:  w = −π/2 + ψ / (2β)
    swing    ψ ≥  2πβ:  w =  π/2 + (ψ − 2πβ) / (2(1 − β))

β = 1/2 is the identity (w ≡ φ mod 2π): Eq. 1's symmetric sine.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

TAU = 2.0 * math.pi
HALF_PI = 0.5 * math.pi


def bi_gd_cpg(omega_p: float, omega_q: float) -> tuple[float, float]:
    """Network frequency and duty factor of Eq. 4's swing/support frequencies.

    ``omega_p`` (swing) and ``omega_q`` (support) in rad per unit time; returns
    ``(omega, beta)`` with the base period T = π/ω_q + π/ω_p = 2π/ω and
    β = ω_p / (ω_p + ω_q) the support fraction.
    """
    if not (omega_p > 0.0 and omega_q > 0.0):
        raise ValueError(f"ω_p and ω_q must be > 0, got {omega_p}, {omega_q}")
    period = math.pi / omega_q + math.pi / omega_p
    return TAU / period, omega_p / (omega_p + omega_q)


class DutyWarp:
    """w(φ, β) and ẇ (module docstring) by table lookup; tables are rebuilt when β moves.

    All three of w, dw/dφ and ∂w/∂β are piecewise linear in ψ with one break at 2πβ,
    so each is one :func:`numpy.interp` over four points (the break doubled).
    """

    def __init__(self) -> None:
        self._beta = math.nan
        self._knots = self._w = self._slope = self._dbeta = np.zeros(4)

    def _tables(self, beta: float) -> None:
        edge = TAU * beta
        self._knots = np.array([0.0, edge, edge, TAU])
        self._w = np.array([-HALF_PI, HALF_PI, HALF_PI, 3.0 * HALF_PI])
        hs, hw = 0.5 / beta, 0.5 / (1.0 - beta)
        self._slope = np.array([hs, hs, hw, hw])
        # ∂w/∂β: −ψ/(2β²) in support (−π/β at the break), (w − 3π/2)/(1 − β) in swing.
        self._dbeta = np.array([0.0, -math.pi / beta, -math.pi / (1.0 - beta), 0.0])
        self._beta = beta

    def __call__(self, phase: FloatArray, phase_rate: FloatArray, beta: float,
                 beta_rate: float) -> tuple[FloatArray, FloatArray]:
        """Warped phase w [rad] and ẇ for ``phase`` [rad] and ``phase_rate`` (batch, n).

        ``beta`` is the current duty factor in (0, 1), ``beta_rate`` its time derivative.
        For β = 1/2 at rest the inputs themselves are returned (w ≡ φ): callers must not
        write to them.
        """
        if beta == 0.5 and beta_rate == 0.0:
            return phase, phase_rate
        if beta != self._beta:
            self._tables(beta)
        psi = np.add(phase, HALF_PI)
        np.mod(psi, TAU, out=psi)
        w: FloatArray = np.interp(psi, self._knots, self._w)
        w_rate: FloatArray = np.interp(psi, self._knots, self._slope)
        w_rate *= phase_rate
        if beta_rate != 0.0:
            w_rate += np.interp(psi, self._knots, self._dbeta) * beta_rate
        return w, w_rate
