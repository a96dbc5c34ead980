"""Matsuoka baseline: its targets (frequency, amplitude, lags), knee half-wave, stop, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits import gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import Attitude, GaitCommand
from controllers.matsuoka import Matsuoka

HEX, QUAD = hexapod_layout(), quadruped_layout()
DT = 0.01


def _signals(layout: RobotLayout, gait: str, seconds: float, command: GaitCommand | None = None,
             batch: int = 1) -> tuple[np.ndarray, np.ndarray, Matsuoka]:
    """Thigh and knee signals in CPG units, (ticks, n_legs), of row 0."""
    m = Matsuoka(layout, gaits_for(layout), batch=batch, gait=gait)
    command = command or GaitCommand(gait)
    thigh = [layout.joint_names.index(f"{leg}_thigh") for leg in layout.leg_names]
    knee = [layout.joint_names.index(f"{leg}_knee") for leg in layout.leg_names]
    pos = np.array([m.step(DT, command, None).position[0] for _ in range(round(seconds / DT))])

    def signal(idx: list[int]) -> np.ndarray:
        js = [layout.joints[i] for i in idx]
        neutral = np.array([j.neutral for j in js])
        gain = np.array([j.direction * j.scale for j in js])
        return (pos[:, idx] - neutral) / gain

    return signal(thigh), signal(knee), m


def _period(x: np.ndarray) -> float:
    up = np.where((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    crossings = up * DT + (-x[up]) / (x[up + 1] - x[up]) * DT
    return float(np.diff(crossings).mean())


def _lags(x: np.ndarray, omega: float) -> np.ndarray:
    """Lag of each column behind column 0 [rad] from the fundamental over one period."""
    t = np.arange(x.shape[0]) * DT
    phase = np.angle((x * np.exp(-1j * omega * t)[:, None]).sum(axis=0))
    lags: np.ndarray = np.mod(phase[0] - phase, 2 * math.pi)
    return lags


def test_the_measured_cycle_constants_give_the_target_period_and_amplitude() -> None:
    # Trot's 0/π lags are exact for the coupling, so the locked cycle is the free one.
    preset = gaits_for(QUAD)["trot"]
    thigh, _, _ = _signals(QUAD, "trot", 30.0)
    last = thigh[-round(8 / DT):]
    target = 2 * math.pi / preset.omega_per_second
    assert _period(last[:, 0]) == pytest.approx(target, rel=2e-3)
    assert (last.max() - last.min()) / 2 == pytest.approx(preset.thigh, rel=2e-3)


@pytest.mark.parametrize(("layout", "gait", "amp_tol"), [
    (QUAD, "walk", 0.05), (QUAD, "trot", 0.005), (QUAD, "gallop", 0.005), (HEX, "tripod", 0.005)])
def test_locks_to_the_preset_lags_frequency_and_amplitude(layout: RobotLayout, gait: str,
                                                          amp_tol: float) -> None:
    preset = gaits_for(layout)[gait]
    omega = preset.omega_per_second
    period = 2 * math.pi / omega
    thigh, _, _ = _signals(layout, gait, 20.0)
    last = thigh[-round(period / DT):]
    wanted = np.array([preset.lag(leg) for leg in layout.leg_names])
    wanted = np.mod(wanted - wanted[0], 2 * math.pi)
    error = np.angle(np.exp(1j * (_lags(last, omega) - wanted)))
    assert np.abs(error).max() < 0.05
    amplitude = (thigh[-round(5 / DT):].max(axis=0) - thigh[-round(5 / DT):].min(axis=0)) / 2
    assert amplitude == pytest.approx(np.full(len(layout.legs), preset.thigh), rel=amp_tol)
    assert _period(thigh[-round(8 / DT):, 0]) == pytest.approx(period, rel=0.02)


def test_speed_scales_the_frequency() -> None:
    preset = gaits_for(QUAD)["trot"]
    thigh, _, _ = _signals(QUAD, "trot", 20.0, GaitCommand("trot", speed=1.5))
    expected = 2 * math.pi / (preset.omega_per_second * 1.5)
    assert _period(thigh[-round(8 / DT):, 0]) == pytest.approx(expected, rel=3e-3)


def test_knee_lifts_only_while_the_thigh_falls_and_peaks_at_its_amplitude() -> None:
    preset = gaits_for(QUAD)["gallop"]
    thigh, knee, _ = _signals(QUAD, "gallop", 15.0)
    thigh, knee = thigh[-round(4 / DT):], knee[-round(4 / DT):]
    rising = np.diff(thigh, axis=0) > 1e-6
    assert np.all(np.abs(knee[1:][rising]) < 0.02 * preset.knee)
    assert knee.max() == pytest.approx(preset.knee, rel=0.01)
    assert knee.min() >= 0.0


def test_rows_agree_targets_stay_in_limits_and_runs_repeat_bit_for_bit() -> None:
    gaits = gaits_for(HEX)
    one, two = Matsuoka(HEX, gaits, batch=3), Matsuoka(HEX, gaits, batch=3)
    command = GaitCommand("tripod", amplitude=2.0, speed=3.0)
    lower, upper = HEX.joint_array("lower"), HEX.joint_array("upper")
    for k in range(600):
        attitude = Attitude(0.1, -0.1, 0.3) if k % 2 else np.full((3, 3), 0.2)  # ignored
        a, b = one.step(DT, command, attitude), two.step(DT, command, None)
        assert a.position.shape == a.velocity.shape == (3, len(HEX.joints))
        assert np.array_equal(a.position, b.position)
        assert np.array_equal(a.velocity, b.velocity)
        assert np.all(a.position >= lower) and np.all(a.position <= upper)
        assert np.array_equal(a.position[0], a.position[2])


@pytest.mark.parametrize("gait", ["trot", "walk"])
def test_velocity_is_the_derivative_of_the_position_and_nothing_jumps(gait: str) -> None:
    dt = 0.005
    m = Matsuoka(QUAD, gaits_for(QUAD), gait=gait)
    outs = [m.step(dt, GaitCommand(gait), None) for _ in range(2400)]
    pos = np.array([o.position[0] for o in outs])[-1000:]
    vel = np.array([o.velocity[0] for o in outs])[-1000:]
    # Per tick, trapezoidally: y = max(0, u) puts kinks in the signals, so a central
    # difference would not do; a jump (the knee at lift-off or touchdown) would show.
    residual = np.abs(np.diff(pos, axis=0) - 0.5 * (vel[1:] + vel[:-1]) * dt)
    assert residual.max() < 0.004
    # FL thigh and knee move: the knee through its whole Eq. 5 lift A_k (scale 1)
    assert np.ptp(pos[:, 1]) > 0.1
    assert np.ptp(pos[:, 2]) == pytest.approx(gaits_for(QUAD)[gait].knee, rel=0.02)


def test_stop_returns_to_the_stand_pose_and_walk_starts_again() -> None:
    m = Matsuoka(QUAD, gaits_for(QUAD), gait="walk")
    for _ in range(500):
        m.step(DT, GaitCommand("walk"), None)
    assert not m.is_stopped
    for _ in range(1500):
        out = m.step(DT, GaitCommand("walk", walking=False), None)
    assert m.is_stopped
    assert np.allclose(out.position[0], m.stand_pose(), atol=1e-3)
    assert np.all(m.support)
    thigh, _, _ = _signals(QUAD, "walk", 1.0)  # a fresh one starts standing
    assert np.abs(thigh[0]).max() < 0.05 * gaits_for(QUAD)["walk"].thigh
    assert np.abs(thigh[-1]).max() > 0.3 * gaits_for(QUAD)["walk"].thigh
    for _ in range(800):
        out = m.step(DT, GaitCommand("walk"), None)
    assert np.ptp(out.position[0]) > 0 and not m.is_stopped


def _state(m: Matsuoka) -> tuple[np.ndarray, ...]:
    return m._u.copy(), m._v.copy(), m._amp.copy(), np.array([m._omega])


@pytest.mark.parametrize(("command", "dt", "message"), [
    (GaitCommand("moonwalk"), DT, "unknown gait 'moonwalk'; known gaits: walk, trot"),
    (GaitCommand("walk"), math.nan, "dt must be a finite number"),
    (GaitCommand("walk"), -0.01, "dt must be a finite number"),
    ("walk", DT, "command must be a GaitCommand, got str"),
])
def test_bad_input_is_refused_and_changes_nothing(command: object, dt: float,
                                                  message: str) -> None:
    m = Matsuoka(QUAD, gaits_for(QUAD), gait="trot")
    for _ in range(50):
        m.step(DT, GaitCommand("trot"), None)
    before = _state(m)
    with pytest.raises(ValueError, match=message):
        m.step(dt, command, None)  # type: ignore[arg-type]
    assert all(np.array_equal(a, b) for a, b in zip(before, _state(m), strict=True))
    assert m.gait == "trot"


def test_asymmetric_duty_gaits_are_refused() -> None:
    m = Matsuoka(HEX, gaits_for(HEX))
    with pytest.raises(ValueError, match=r"gait 'wave' has duty 0\.833; the Matsuoka baseline"):
        m.step(DT, GaitCommand("wave"), None)
    with pytest.raises(ValueError, match=r"duty 0\.667"):
        Matsuoka(HEX, gaits_for(HEX), gait="tetrapod")


def test_construction_refuses_mismatched_presets_and_batches() -> None:
    with pytest.raises(ValueError, match="covers legs"):
        Matsuoka(QUAD, gaits_for(HEX))
    with pytest.raises(ValueError, match="at least one preset"):
        Matsuoka(QUAD, {})
    with pytest.raises(ValueError, match="unknown gait 'pace'"):
        Matsuoka(QUAD, gaits_for(QUAD), gait="pace")
    with pytest.raises(ValueError, match="batch must be an int"):
        Matsuoka(QUAD, gaits_for(QUAD), batch=0)
