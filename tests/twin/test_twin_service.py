"""``gaitd sim --physics``: the same service, drivers and buses, with the twin as the body."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from simrun import shipped, tolerant_copy

from firmware_host.cli import main
from firmware_host.description.model import RobotDescription
from firmware_host.runner import run_service
from firmware_host.service import Service, walk_when_standing
from firmware_host.service_io import ServiceLinks
from firmware_host.simulation import SimulatedRobot


@pytest.mark.slow
def test_gaitd_sim_physics_runs_end_to_end(tmp_path: Path) -> None:
    config = tolerant_copy("hexapod", tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "sim", "--physics", "--config", str(config),
         "--duration", "4", "--no-network"],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "mujoco body" in done.stderr
    assert "mode stand -> walk" in done.stderr and "mode rest -> unloaded" in done.stderr
    assert "final mode unloaded" in done.stdout


@pytest.mark.slow
def test_the_service_walks_the_twin_forward() -> None:
    with SimulatedRobot(shipped("hexapod"), plant="mujoco") as robot:
        summary = run_service(robot.description, ServiceLinks(echo_log=False), duration=8.5,
                              script=walk_when_standing("tripod"))
        history = robot.request("history")
    assert summary.faults == [] and summary.final_mode == "unloaded"
    bodies = [body for _, _, body in history]
    x = np.array([b.x for b in bodies])
    z = np.array([b.z for b in bodies])
    assert z.max() > z[0] + 0.01  # it powered up folded and stood up on its own servos
    # Stride cycles the servos made (FL thigh rising through neutral): on a loaded machine
    # the service and the world may stall for seconds, so headway is judged per cycle
    # made: ≈ 0.11 m on an idle machine, ≈ 0.04 m with the world process starved of CPU.
    thigh = np.array([q[0] for _, q, _ in history])
    cycles = int(np.sum((thigh[:-1] < 0.0) & (thigh[1:] >= 0.0)))
    assert cycles >= 2
    assert x.max() > 0.025 * cycles
    assert max(abs(b.roll) for b in bodies) < 0.2 and max(abs(b.pitch) for b in bodies) < 0.2


def test_rough_ground_needs_physics(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--terrain", "rough", "--no-network", "--duration", "1"]) == 2
    assert "--terrain rough needs --physics" in capsys.readouterr().err


def _standing_knee_give(description: RobotDescription, duration: float) -> np.ndarray:
    """Run ``description`` on the physics world without a walk; per knee, the median of
    target − measured over the last ticks it stood."""
    knees = [i for i, j in enumerate(description.joints) if j.name.endswith("_knee")]
    give: list[np.ndarray] = []

    def watch(service: Service) -> None:
        if service.mode.value == "stand":
            give.append(service.safety.last[knees] - service.hardware.positions[knees])

    with SimulatedRobot(description, plant="mujoco") as robot:
        summary = run_service(robot.description, ServiceLinks(echo_log=False),
                              duration=duration, script=watch)
    assert summary.faults == [] and summary.final_mode == "unloaded"
    assert len(give) > 20, "the robot never stood"
    out: np.ndarray = np.median(np.array(give[-20:]), axis=0)
    return out


@pytest.mark.slow
def test_the_quadrupeds_motors_feel_the_twins_load() -> None:
    """In the physics world each MIT motor is its joint: standing, the driver measures the
    knees below their targets by the give of kp 2000 under 50 kg (not where an unloaded
    motor would settle, on its target)."""
    settled = _standing_knee_give(shipped("quadruped"), 2.5)
    assert np.all(np.abs(settled) > 0.008), settled


@pytest.mark.slow
def test_the_hexapods_servos_report_the_twins_joints() -> None:
    """The servos' own motion is the twin's target; what they report is where the twin's
    joint is. With a soft position loop (kp 4 N·m/rad, a fifth of the LX-224HV's) the
    standing knees sit well below their targets (an unloaded servo reports its target)."""
    hexapod = shipped("hexapod")
    assert hexapod.servo is not None
    settled = _standing_knee_give(replace(hexapod, servo=replace(hexapod.servo, kp=4.0)), 4.5)
    assert np.all(np.abs(settled) > 0.008), settled  # 2 position units; rounding is 0.5
