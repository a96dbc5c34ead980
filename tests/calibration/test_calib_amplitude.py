"""Amplitude design (Eq. 7–10): hand-computed values, the twin's kinematics, bad input."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from calibration.amplitude import (
    design,
    knee_amplitude,
    knee_amplitude_two_link,
    leg_model,
    stride,
    thigh_amplitude,
)
from controllers.gaits import HEXAPOD_GAITS, QUADRUPED_GAITS
from firmware_host.cli import main
from firmware_host.description.load import shipped_description_path
from sim_stub.geometry import LegJoints, build_legs
from sim_stub.plant import LegGeometry, foot_position


def test_eq7_and_eq8_by_hand() -> None:
    # Eq. 7: S = 0.2 m, L = 0.5 m: arcsin(0.2 / 2) = 0.100167 rad; Eq. 8 with β = 1/2 agrees.
    assert thigh_amplitude(0.2, 0.5, 0.5) == pytest.approx(0.1001674212, abs=1e-10)
    # β = 2/3, S = 0.09 m, L = 0.12 m: arcsin(0.06 / 0.24) = arcsin(0.25) = 0.252680 rad.
    assert thigh_amplitude(0.09, 2 / 3, 0.12) == pytest.approx(0.2526802551, abs=1e-10)
    assert stride(0.2526802551, 2 / 3, 0.12) == pytest.approx(0.09, abs=1e-10)


def test_eq9_and_eq10_by_hand() -> None:
    # l₂ = 0.35 m at θ₂ = 0.6 rad, H = 0.05 m: arccos(cos 0.6 − 0.05/0.35) − 0.6.
    assert knee_amplitude_two_link(0.05, 0.35, 0.6) == pytest.approx(0.2196480770, abs=1e-9)
    quad = leg_model("quadruped")
    assert quad.clearance(0.2196480770) == pytest.approx(0.05, abs=1e-10)
    assert knee_amplitude(quad, 0.05) == pytest.approx(0.2196480770, abs=1e-9)
    # Hexapod, k₁ = 0.5, A_k = 0.25: 0.075·sin 0.25 + 0.13·(1 − cos 0.375) = 0.0275893 m.
    hexa = leg_model("hexapod", ankle_ratio=0.5)
    assert hexa.clearance(0.25) == pytest.approx(0.0275893061, abs=1e-9)
    assert knee_amplitude(hexa, 0.0275893061) == pytest.approx(0.25, abs=1e-9)


def test_lever_arms_come_from_the_twin_geometry() -> None:
    assert leg_model("quadruped").lever_arm == pytest.approx(0.7 * math.cos(0.6))
    assert leg_model("hexapod").lever_arm == pytest.approx(0.045 + 0.075)


def _quad_leg() -> tuple[LegGeometry, np.ndarray]:
    (leg,) = build_legs("quadruped", [LegJoints("FL", "left", "front", 0, 1, None,
                                                (1.2, -2.0), (1.0, -1.0))])
    return leg, np.array([1.2, -2.0])


def _hex_leg() -> tuple[LegGeometry, np.ndarray]:
    (leg,) = build_legs("hexapod", [LegJoints("ML", "left", "middle", 0, 1, 2,
                                              (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))])
    return leg, np.zeros(3)


@pytest.mark.parametrize(("kind", "make", "ratio"), [("quadruped", _quad_leg, 0.0),
                                                     ("hexapod", _hex_leg, 0.5)])
def test_designed_amplitudes_move_the_twin_foot_as_asked(
        kind: str, make: Callable[[], tuple[LegGeometry, np.ndarray]], ratio: float) -> None:
    leg, q0 = make()
    model = leg_model(kind, ankle_ratio=ratio)  # type: ignore[arg-type]
    d = design(model, step_length=0.12, clearance=0.02, duty=2 / 3)
    front, back = q0.copy(), q0.copy()
    front[0] -= d.thigh  # signal −A_h (touchdown) and +A_h (lift-off); direction +1
    back[0] += d.thigh
    chord = np.subtract(foot_position(leg, front), foot_position(leg, back))[:2]
    assert np.hypot(*chord) == pytest.approx(d.duty * d.step_length, rel=1e-9)
    lifted = q0.copy()
    lifted[1] += d.knee * (-1.0 if kind == "quadruped" else 1.0)
    if kind == "hexapod":
        lifted[2] += d.ankle
    rise = foot_position(leg, lifted)[2] - foot_position(leg, q0)[2]
    assert rise == pytest.approx(0.02, rel=1e-9)


def test_design_reproduces_the_strides_the_presets_imply() -> None:
    walk = QUADRUPED_GAITS["walk"]
    quad = leg_model("quadruped")
    s = stride(walk.thigh * 0.0952, walk.duty, quad.lever_arm)
    h = quad.clearance(walk.knee)
    d = design(quad, s, h, walk.duty, scales=(0.0952, 1.0, 1.0))
    assert (d.thigh_cpg, d.knee_cpg, d.ankle_cpg) == pytest.approx((walk.thigh, walk.knee, 0.0))
    wave = HEXAPOD_GAITS["wave"]
    hexa = leg_model("hexapod", ankle_ratio=wave.ankle / wave.knee)
    d = design(hexa, stride(wave.thigh * 0.05, wave.duty, hexa.lever_arm),
               hexa.clearance(wave.knee), wave.duty, scales=(0.05, 1.0, 1.0))
    assert (d.thigh_cpg, d.knee_cpg, d.ankle_cpg) == pytest.approx(
        (wave.thigh, wave.knee, wave.ankle))


@pytest.mark.parametrize(("call", "message"), [
    (lambda: thigh_amplitude(2.2, 0.5, 0.5), "needs a stance chord of 1.100 m; the leg sweeps "
                                             "at most 1.000 m"),
    (lambda: thigh_amplitude(3.0, 0.5, 0.5), "the leg sweeps at most 1.000 m"),
    (lambda: thigh_amplitude(0.1, 1.0, 0.5), r"duty must be in \(0, 1\)"),
    (lambda: thigh_amplitude(-0.1, 0.5, 0.5), "step_length must be a finite number > 0"),
    (lambda: thigh_amplitude(math.nan, 0.5, 0.5), "step_length must be"),
    (lambda: stride(2.0, 0.5, 0.5), r"thigh amplitude must be in \[0, π/2\]"),
    (lambda: knee_amplitude_two_link(0.8, 0.35, 0.6), "lifts the foot at most 0.639 m"),
    (lambda: knee_amplitude(leg_model("hexapod"), 0.5), "the hexapod leg lifts its foot at most"),
    (lambda: knee_amplitude(leg_model("quadruped"), 0.0), "clearance must be a finite number > 0"),
    (lambda: leg_model("quadruped", ankle_ratio=0.5), "the quadruped has no ankle"),
    (lambda: leg_model("hexapod", ankle_ratio=-1.0), "ankle_ratio must be"),
    (lambda: leg_model("octopod"), "unknown robot kind 'octopod'"),  # type: ignore[arg-type]
    (lambda: design(leg_model("hexapod"), 0.1, 0.02, 0.5, scales=(0.0, 1.0, 1.0)),
     "thigh scale must be"),
])
def test_impossible_or_bad_requests_are_clear_errors(call: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()  # type: ignore[operator]


def test_gaitd_calibrate_amplitudes_prints_strides_clearances_and_designs(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "amplitudes", "--robot", "quadruped"]) == 0
    out = capsys.readouterr().out
    walk = next(line for line in out.splitlines() if line.startswith("walk "))
    # R = 1.05 × 0.0952 = 0.1000 rad → S = 4·L·sin(0.1) = 0.2306 m, at 0.5 Hz 0.1153 m/s.
    assert walk.split()[4:8] == ["0.1000", "0.2306", "0.1153", "0.0948"]
    assert main(["calibrate", "amplitudes", "--config", str(shipped_description_path("hexapod")),
                 "--step-length", "0.1", "--clearance", "0.03"]) == 0
    out = capsys.readouterr().out
    assert "designed for S = 0.1 m, H = 0.03 m" in out
    tripod = [line for line in out.splitlines() if line.startswith("tripod ")][-1]
    assert tripod.split()[2:4] == [f"{math.asin(0.25 * 0.1 / 0.12):.4f}",
                                   f"{math.asin(0.25 * 0.1 / 0.12) / 0.05:.3f}"]
    assert main(["calibrate", "amplitudes", "--robot", "hexapod", "--step-length", "1.0",
                 "--clearance", "0.03"]) == 2
    out, err = capsys.readouterr()
    assert "cannot: a stride of 1.0 m" in out
    assert err.startswith("gaitd calibrate amplitudes: S = 1 m, H = 0.03 m cannot be made by "
                          "tripod, tetrapod, wave: a stride of 1.0 m")


@pytest.mark.parametrize(("robot", "gait"), [("hexapod", "tripod"), ("quadruped", "walk")])
def test_gaitd_calibrate_amplitudes_writes_the_design_into_a_copy(
        robot: str, gait: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "designed.toml"
    assert main(["calibrate", "amplitudes", "--robot", robot, "--step-length", "0.12",
                 "--clearance", "0.025", "--gait", gait, "--out", str(out)]) == 0
    assert f"{gait}: joint scales thigh " in capsys.readouterr().out
    # The copy walks the gait with the designed stride and clearance (the first table) ...
    assert main(["calibrate", "amplitudes", "--config", str(out), "--gait", gait]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith(f"{gait} "))
    assert (row.split()[5], row.split()[8]) == ("0.1200", "0.0250")
    # ... and differs from the shipped description in joint scales only.
    shipped = shipped_description_path(robot).read_text().splitlines()
    written = out.read_text().splitlines()
    assert len(written) >= len(shipped)
    assert [line for line in written if not line.startswith("scale = ")] == [
        line for line in shipped if not line.startswith("scale = ")]
    assert main(["check-config", str(out)]) == 0


def test_gaitd_calibrate_amplitudes_writes_nothing_for_an_impossible_design(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "designed.toml"
    assert main(["calibrate", "amplitudes", "--step-length", "0.5", "--clearance", "0.03",
                 "--gait", "wave", "--out", str(out)]) == 2
    assert "cannot be made by wave: a stride of 0.5 m" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["--step-length", "0.1"], "give --step-length and --clearance together"),
    (["--step-length", "-0.1", "--clearance", "0.02"], "--step-length must be a positive"),
    (["--config", "/nonexistent.toml"], "cannot read the file"),
    (["--gait", "tripd"], "--gait: unknown gait 'tripd'; known gaits: tripod, tetrapod, wave; "
                          "did you mean 'tripod'?"),
    (["--gait", "tripod", "--out", "x.toml"], "--out needs --gait, --step-length and --clearance"),
    (["--gait", "tripod", "--step-length", "0.1", "--clearance", "0.03", "--out",
      "/nonexistent/x.toml"], "no directory /nonexistent for --out"),
])
def test_gaitd_calibrate_amplitudes_refuses_bad_requests(
        argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "amplitudes", *argv]) == 2
    assert message in capsys.readouterr().err


def test_the_quadruped_knee_amplitudes_are_eq_10_for_the_chosen_clearances() -> None:
    """Issue 12: A_k is designed (Eq. 10) for H = 0.02 m on the shipped leg, H = 0.03 m for
    the slope device's presets (docs/twin.md); the physical robot's presets keep Fig. 25b's
    0.25."""
    quad = leg_model("quadruped")
    for name, preset in QUADRUPED_GAITS.items():
        if name.endswith("-robot"):
            assert preset.knee == 0.25
        else:
            clearance = 0.03 if name.endswith("-slope") else 0.02
            assert preset.knee == pytest.approx(knee_amplitude(quad, clearance), abs=1e-4)
