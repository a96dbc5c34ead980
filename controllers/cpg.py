"""The GD-CPG oscillator network of Eq. 1–3 (Bing et al., as used in §3.1), stepped exactly.

For n oscillators in a chain, with a leading batch axis on every state array:

    φ̇ = Ω + diag(μ)·L·φ + diag(μ)·B₀·ϑ                  (Eq. 1–3)
    r̈ = a·(a/4·(R − r) − ṙ),   c̈ = a·(a/4·(C − c) − ċ)   (Eq. 1, per oscillator a_i)

L is the chain Laplacian (the paper's M without μ) and B₀ the ±1 band (the paper's N).
μ multiplies the Θ̃ term: the paper prints N without μ, which makes the phase differences
settle at Θ̃/μ, equal to Θ̃ only for μ = 1 (docs/design.md §3). Ω and ϑ are the frequency ω and
the desired phase differences Θ̃ passed through the same critically damped filter as R
and C, at the rate ``pattern_rate``, and so is the duty factor β of the BI-GD-CPG warp
(Eq. 4, :mod:`controllers.duty`): a gait change then moves the whole gait pattern
together and smoothly instead of kicking every phase at once. At rest Ω = ω, ϑ = Θ̃ and
the network is exactly Eq. 1.

Phase offsets are lags (docs/design.md §3): an oscillator with offset ψ reaches each point of its
cycle ψ/ω after one with offset 0, so neighbours target Θ̃_i = ψ_{i+1} − ψ_i. Between
parameter changes the system is linear time-invariant; :meth:`GDCPG.step` applies its
exact propagator (:mod:`controllers.exact`), so results do not depend on how a time span is
cut into steps. Time unit: whatever ``dt`` is in; ω in rad per that unit, μ, a and
``pattern_rate`` in 1 per that unit.

Several amplitude channels per oscillator (``amplitude_channels``) share the oscillator's
filter: the locomotion pipeline uses them for the thigh (R), knee (A_k) and ankle (A_a)
amplitudes of Eq. 5–6, so that the mappings see smoothly changing amplitudes too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controllers import duty
from controllers.exact import Stepper, critically_damped

FloatArray = npt.NDArray[np.float64]
ArrayLike = float | npt.ArrayLike

_WRAP_AT = 2.0 * math.pi * 1024.0  # common 2π shift keeps phases small (L·1 = 0)
_SETTLED = 1e-12


def _rates(name: str, value: ArrayLike, n: int) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {arr.tolist()}")
    return arr


def _target(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    try:
        out = np.broadcast_to(arr, shape).copy()
    except ValueError:
        raise ValueError(f"{name} must broadcast to {shape}, got shape {arr.shape}") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite")
    return out


@dataclass(frozen=True)
class CPGState:
    """Everything :meth:`GDCPG.restore` needs to continue bit-exactly (arrays read-only)."""

    state: FloatArray
    rate: FloatArray
    inputs: FloatArray
    lags: FloatArray
    mu: FloatArray
    a: FloatArray
    pattern_rate: float
    beta: tuple[float, float, float]  # value, rate, target


class GDCPG:
    """A batch of chain GD-CPG networks (module docstring).

    ``n`` oscillators, ``mu`` and ``a`` scalars or (n,) arrays [1/time], ``batch`` ≥ 1
    independent copies. ``pattern_rate`` [1/time] filters ω, Θ̃ and β (default: min a).
    """

    def __init__(self, n: int, mu: ArrayLike, a: ArrayLike, batch: int = 1, *,
                 pattern_rate: float | None = None, amplitude_channels: int = 1) -> None:
        if not isinstance(n, int) or n < 2:
            raise ValueError(f"n must be an int ≥ 2 (a chain), got {n!r}")
        if not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch must be an int ≥ 1, got {batch!r}")
        if not isinstance(amplitude_channels, int) or amplitude_channels < 1:
            raise ValueError(f"amplitude_channels must be an int ≥ 1, got {amplitude_channels!r}")
        self.n, self.batch, self.channels = n, batch, amplitude_channels
        k = amplitude_channels
        # State z: φ | r (k·n) | ṙ (k·n) | c | ċ | ϑ (n−1) | ϑ̇ (n−1) | Ω | Ω̇
        self._sl_phi = slice(0, n)
        self._sl_r = slice(n, n + k * n)
        self._sl_rd = slice(n + k * n, n + 2 * k * n)
        o = n + 2 * k * n
        self._sl_c, self._sl_cd = slice(o, o + n), slice(o + n, o + 2 * n)
        o += 2 * n
        self._sl_th, self._sl_thd = slice(o, o + n - 1), slice(o + n - 1, o + 2 * (n - 1))
        o += 2 * (n - 1)
        self._sl_om, self._sl_omd = slice(o, o + n), slice(o + n, o + 2 * n)
        self.dim = o + 2 * n
        # Inputs u: ω | R (k·n) | C | Θ̃ (n−1)
        self._in_omega = slice(0, n)
        self._in_R = slice(n, n + k * n)
        self._in_C = slice(n + k * n, 2 * n + k * n)
        self._in_theta = slice(2 * n + k * n, 3 * n + k * n - 1)
        self.inputs_dim = m = 3 * n + k * n - 1
        # [u | z | ż] lives in one buffer, so the read-only views below stay valid; a step
        # is one matmul of [u | z] into the scratch buffer [z' | ż'] and a copy back.
        self._buf = np.zeros((batch, m + 2 * self.dim))
        self._scratch = np.zeros((batch, 2 * self.dim))
        self._inputs = self._buf[:, :m]
        self._lags = np.zeros((batch, n))  # target lags as given, before unwrapping
        self._make_views()
        self._warp = duty.DutyWarp()
        self._beta = self._beta_target = 0.5
        self._beta_rate = 0.0
        self._set_rates(_rates("mu", mu, n), _rates("a", a, n), pattern_rate)

    # ------------------------------------------------------------------ parameters
    def set_rates(self, mu: ArrayLike, a: ArrayLike, pattern_rate: float | None = None) -> None:
        """Change μ, a [1/time] and the pattern filter rate; the state carries on."""
        mu_a, a_a = _rates("mu", mu, self.n), _rates("a", a, self.n)
        if (np.array_equal(mu_a, self._mu) and np.array_equal(a_a, self._a)
                and (pattern_rate is None or pattern_rate == self._pattern_rate)):
            return
        self._set_rates(mu_a, a_a, pattern_rate)

    def _set_rates(self, mu: FloatArray, a: FloatArray, pattern_rate: float | None) -> None:
        rate = float(a.min()) if pattern_rate is None else pattern_rate
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"pattern_rate must be finite and > 0, got {pattern_rate!r}")
        self._mu, self._a, self._pattern_rate = mu, a, float(rate)
        self._build_system()
        self._refresh_rate()

    def _build_system(self) -> None:
        n, k, d = self.n, self.channels, self.dim
        lap = np.zeros((n, n))
        band = np.zeros((n, n - 1))
        for i in range(n - 1):
            lap[i, i] -= 1.0
            lap[i + 1, i + 1] -= 1.0
            lap[i, i + 1] = lap[i + 1, i] = 1.0
            band[i, i], band[i + 1, i] = 1.0, -1.0
        a_mat = np.zeros((d, d))
        b_mat = np.zeros((d, self.inputs_dim))
        a_mat[self._sl_phi, self._sl_phi] = self._mu[:, None] * lap
        a_mat[self._sl_phi, self._sl_th] = self._mu[:, None] * band
        a_mat[self._sl_phi, self._sl_om] = np.eye(n)

        def filt(pos: int, vel: int, inp: int, rate: float) -> None:
            a_mat[pos, vel] = 1.0
            a_mat[vel, pos] = -0.25 * rate * rate
            a_mat[vel, vel] = -rate
            b_mat[vel, inp] = 0.25 * rate * rate

        for ch in range(k):
            for i in range(n):
                j = ch * n + i
                filt(self._sl_r.start + j, self._sl_rd.start + j, self._in_R.start + j,
                     self._a[i])
        for i in range(n):
            filt(self._sl_c.start + i, self._sl_cd.start + i, self._in_C.start + i, self._a[i])
        for i in range(n - 1):
            filt(self._sl_th.start + i, self._sl_thd.start + i, self._in_theta.start + i,
                 self._pattern_rate)
        for i in range(n):
            filt(self._sl_om.start + i, self._sl_omd.start + i, self._in_omega.start + i,
                 self._pattern_rate)
        self._stepper = Stepper(a_mat, b_mat)

    def set_targets(self, omega: ArrayLike, R: ArrayLike, C: ArrayLike, offsets: ArrayLike,
                    duty: float = 0.5) -> None:
        """Targets of Eq. 1 and the duty factor of Eq. 4.

        ``omega`` [rad/time], ``R`` (amplitude, CPG units; (…, n) or with channels
        (…, channels, n)), ``C`` (offset, CPG units) and ``offsets`` (phase lags [rad])
        broadcast to (batch, n). ``duty`` β ∈ (0, 1). Each new lag pattern is taken
        modulo 2π per oscillator, nearest the pattern now in force, so no leg travels
        more than half a cycle to reach it. Nothing changes if any value is invalid.
        """
        b, n, k = self.batch, self.n, self.channels
        omega_a = _target("omega", omega, (b, n))
        r_a = _target("R", R, (b, n) if k == 1 else (b, k, n)).reshape(b, k, n)
        if np.any(r_a < 0.0):
            raise ValueError("R (amplitude) must be ≥ 0")
        c_a = _target("C", C, (b, n))
        lags = _target("offsets", offsets, (b, n))
        if not (isinstance(duty, int | float) and math.isfinite(duty) and 0.0 < duty < 1.0):
            raise ValueError(f"duty must be a number in (0, 1), got {duty!r}")
        current = np.zeros((b, n))
        np.cumsum(self._pattern, axis=1, out=current[:, 1:])  # lag of i behind 0
        self._inputs[:, self._in_omega] = omega_a
        self._inputs[:, self._in_R] = r_a.reshape(b, k * n)
        self._inputs[:, self._in_C] = c_a
        self._lags[...] = lags
        self._inputs[:, self._in_theta] = self._nearest_pattern(current)
        self._beta_target = float(duty)
        self._refresh_rate()

    def _nearest_pattern(self, current: FloatArray) -> FloatArray:
        """Θ̃ for the target lags, each taken mod 2π nearest the ``current`` lags (b, n)."""
        wanted = self._lags - self._lags[:, :1]
        wanted += 2.0 * math.pi * np.round((current - wanted) / (2.0 * math.pi))
        pattern: FloatArray = np.diff(wanted, axis=1)
        return pattern

    def reset(self, phase: ArrayLike, amplitude: ArrayLike = 0.0, offset: ArrayLike = 0.0) -> None:
        """Start from ``phase`` [rad], ``amplitude`` and ``offset`` at rest.

        Shapes broadcast to (batch, n) (amplitude: (batch, channels, n)). Ω, ϑ and β
        start at their targets, velocities at zero; the target lags are taken mod 2π
        nearest the lags of ``phase``.
        """
        b, n, k = self.batch, self.n, self.channels
        phi = _target("phase", phase, (b, n))
        amp = _target("amplitude", amplitude, (b, k, n))
        off = _target("offset", offset, (b, n))
        z = self._z
        z[:] = 0.0
        z[:, self._sl_phi] = phi
        z[:, self._sl_r] = amp.reshape(b, k * n)
        z[:, self._sl_c] = off
        self._inputs[:, self._in_theta] = self._nearest_pattern(phi[:, :1] - phi)
        z[:, self._sl_th] = self._inputs[:, self._in_theta]
        z[:, self._sl_om] = self._inputs[:, self._in_omega]
        self._beta, self._beta_rate = self._beta_target, 0.0
        self._refresh_rate()

    # ------------------------------------------------------------------ stepping
    def step(self, dt: float) -> None:
        """Advance every network by ``dt`` (time units, ≥ 0) exactly."""
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be a finite number ≥ 0, got {dt!r}")
        nxt = self._scratch
        self._stepper.advance(self._uz, nxt, dt)
        if abs(nxt[0, 0]) > _WRAP_AT:
            nxt[:, : self.n] -= (2.0 * math.pi) * np.floor(nxt[:, :1] / (2.0 * math.pi))
        self._zz[...] = nxt
        if self._beta_rate != 0.0 or self._beta != self._beta_target:
            self._step_beta(dt)

    def _step_beta(self, dt: float) -> None:
        m00, m01, m10, m11 = critically_damped(self._pattern_rate, dt)
        err = self._beta - self._beta_target
        err, rate = m00 * err + m01 * self._beta_rate, m10 * err + m11 * self._beta_rate
        if abs(err) < _SETTLED and abs(rate) < _SETTLED * self._pattern_rate:
            err = rate = 0.0
        self._beta, self._beta_rate = self._beta_target + err, rate

    def _refresh_rate(self) -> None:
        """Recompute ż for the current z (after a reset, restore or target change)."""
        self._zrate[...] = self._stepper.derivative(self._inputs, self._z)

    # ------------------------------------------------------------------ state
    def _make_views(self) -> None:
        b, k, n, d, m = self.batch, self.channels, self.n, self.dim, self.inputs_dim

        def view(sl: slice, rate: bool = False) -> FloatArray:
            start = m + (d if rate else 0)
            out = self._buf[:, start + sl.start: start + sl.stop]
            out.flags.writeable = False
            return out

        self._uz = self._buf[:, : m + d]
        self._zz = self._buf[:, m:]
        self._z, self._zrate = self._buf[:, m: m + d], self._buf[:, m + d:]
        self._phase, self._phase_rate = view(self._sl_phi), view(self._sl_phi, rate=True)
        self._amps = view(self._sl_r).reshape(b, k, n)
        self._amp_rates = view(self._sl_rd).reshape(b, k, n)
        self._r, self._r_rate = self._amps[:, 0], self._amp_rates[:, 0]
        self._offset, self._offset_rate = view(self._sl_c), view(self._sl_cd)
        self._pattern = view(self._sl_th)

    # Live read-only views of the state: they change with every step; copy to keep.
    @property
    def phase(self) -> FloatArray:
        """Network phase φ [rad], (batch, n), unwrapped up to a common multiple of 2π."""
        return self._phase

    @property
    def phase_rate(self) -> FloatArray:
        """φ̇ [rad/time], (batch, n)."""
        return self._phase_rate

    @property
    def amplitude(self) -> FloatArray:
        """Amplitude r of the first channel, (batch, n)."""
        return self._r

    @property
    def amplitudes(self) -> FloatArray:
        """All amplitude channels, (batch, channels, n)."""
        return self._amps

    @property
    def amplitude_rates(self) -> FloatArray:
        """ṙ of all channels, (batch, channels, n)."""
        return self._amp_rates

    @property
    def offset(self) -> FloatArray:
        """Offset c, (batch, n)."""
        return self._offset

    @property
    def offset_rate(self) -> FloatArray:
        """ċ, (batch, n)."""
        return self._offset_rate

    @property
    def pattern(self) -> FloatArray:
        """Filtered desired phase differences ϑ [rad], (batch, n − 1)."""
        return self._pattern

    @property
    def duty(self) -> float:
        """Current (filtered) duty factor β."""
        return self._beta

    @property
    def duty_rate(self) -> float:
        """β̇ [1/time]."""
        return self._beta_rate

    def warped(self) -> tuple[FloatArray, FloatArray]:
        """Warped phase w and ẇ of Eq. 4 (:class:`controllers.duty.DutyWarp`), (batch, n)."""
        return self._warp(self._phase, self._phase_rate, self._beta, self._beta_rate)

    def output(self) -> tuple[FloatArray, FloatArray]:
        """x = c + r·sin(w) and its exact time derivative, (batch, n) each (Eq. 1, 4)."""
        w, w_rate = self.warped()
        s = np.sin(w)
        x = np.multiply(self._r, s)
        x += self._offset
        x_rate = np.cos(w)
        x_rate *= self._r
        x_rate *= w_rate
        x_rate += np.multiply(self._r_rate, s, out=s)
        x_rate += self._offset_rate
        return x, x_rate

    def snapshot(self) -> CPGState:
        """An immutable copy of the whole state, targets and rates."""
        def frozen(arr: FloatArray) -> FloatArray:
            out = arr.copy()
            out.flags.writeable = False
            return out

        return CPGState(frozen(self._z), frozen(self._zrate), frozen(self._inputs),
                        frozen(self._lags), frozen(self._mu), frozen(self._a),
                        self._pattern_rate, (self._beta, self._beta_rate, self._beta_target))

    def restore(self, snap: CPGState) -> None:
        """Return to a :meth:`snapshot` of a network of the same shape."""
        if snap.state.shape != (self.batch, self.dim) or snap.inputs.shape != self._inputs.shape:
            raise ValueError(f"snapshot of shape {snap.state.shape} does not fit this network "
                             f"({self.batch}, {self.dim})")
        if not (np.array_equal(snap.mu, self._mu) and np.array_equal(snap.a, self._a)
                and snap.pattern_rate == self._pattern_rate):
            self._set_rates(snap.mu.copy(), snap.a.copy(), snap.pattern_rate)
        self._z[...] = snap.state
        self._zrate[...] = snap.rate
        self._inputs[...] = snap.inputs
        self._lags[...] = snap.lags
        self._beta, self._beta_rate, self._beta_target = snap.beta
