"""Fault policy by injection: a silent motor stops the robot, a quiet IMU only the feedback."""

from __future__ import annotations

import time
from typing import Any

import pytest
from simrun import run_sim, shipped

from firmware_host.description.model import FaultPolicy
from firmware_host.service import Service, walk_when_standing
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

SILENT = {  # robot: (gait, bus, injection, joint) — one MIT motor, one LX-224HV servo
    "quadruped": ("walk", "leg2", {"fault": "silent", "can_id": 3, "silent": True}, "RL_knee"),
    "hexapod": ("tripod", "bus0", {"fault": "Silent", "servo_id": 3}, "FL_ankle"),
}



@pytest.mark.parametrize("robot", SILENT)
def test_silent_joint_mid_walk_estops_by_the_one_time_rule_and_the_loop_runs_on(
    robot: str,
) -> None:
    gait, bus, injection, joint = SILENT[robot]
    # The rule is tested, not a number: long enough that a CPU-starved simulator (a whole
    # bus silent for 0.6 s has been seen on this loaded machine) does not trip it.
    silence_s = 2.0
    description = shipped(robot, faults=FaultPolicy(silent_seconds_to_estop=silence_s))
    marks: dict[str, Any] = {"longest_gap": 0.0}

    def during(sim: SimulatedRobot, service: Service) -> None:
        if "injected" in marks:  # ``now`` is the previous tick's: gaps between collects
            marks["longest_gap"] = max(marks["longest_gap"], service.now - marks["last"])
        marks["last"] = service.now
        if service.mode.value == "walk" and "injected" not in marks and service.t > 1.5:
            sim.request("inject", bus=bus, **injection)
            marks["injected"] = service.tick
        if service.mode.value == "estop" and "estop" not in marks:
            marks["estop"] = service.tick

    run = run_sim(description, duration=5.5, script=walk_when_standing(gait), during=during)
    assert "injected" in marks, run.summary.faults
    assert marks["estop"] > marks["injected"]
    [fault] = run.summary.faults
    assert fault.startswith(f"{joint}: no reply for ")
    # The rule fires at the first collect after the silence passed the bound.
    silent_for = float(fault.split()[-2])
    assert silence_s - 5e-4 <= silent_for <= silence_s + marks["longest_gap"] + 1e-3
    # estop holds: the loop went on ticking to the end of the run, then walked down
    assert run.summary.ticks > marks["estop"] + 0.5 * description.rate_hz
    assert any(line == f"estop: {fault}" for _, _, line in run.log)


def test_quiet_imu_turns_feedback_off_and_walking_continues() -> None:
    description = shipped("hexapod")
    marks: dict[str, Any] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and "quiet" not in marks and service.t > 1.5:
            robot.request("inject", bus="imu", fault="quiet")
            marks["quiet"] = service.t
        if "quiet" in marks and "resumed" not in marks and service.t > marks["quiet"] + 1.0:
            marks["mode_while_quiet"] = service.mode.value
            robot.request("inject", bus="imu", fault="resume")
            marks["resumed"] = service.t

    run = run_sim(description, duration=4.5, script=walk_when_standing("tripod"), during=during)
    assert marks["mode_while_quiet"] == "walk"
    messages = [m for _, _, m in run.log]
    assert any(m.startswith("imu: no attitude for ") and m.endswith("; feedback off, walking on")
               for m in messages)
    assert "imu: attitude back; feedback on" in messages
    assert run.summary.faults == []


def test_overrun_burst_raises_a_warning() -> None:
    description = shipped("quadruped")

    def during(robot: SimulatedRobot, service: Service) -> None:
        if 1.5 < service.t < 1.8:
            time.sleep(2.5 * service.period)  # a tick that overruns its deadline

    run = run_sim(description, duration=3.5, script=walk_when_standing("walk"), during=during)
    assert run.summary.overruns >= description.faults.overrun_burst
    assert any(level == "warning" and "overruns in the last second" in m for _, level, m in run.log)


def test_a_command_the_controller_refuses_changes_nothing() -> None:
    description = shipped("quadruped")
    replies: dict[str, Any] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and "zero" not in replies:
            before = service.state()
            replies["zero"] = service.command("speed", {"speed": 0.0})
            replies["unchanged"] = service.state() == before

    run = run_sim(description, duration=1.5, script=walk_when_standing("walk"), during=during)
    ok, _, error = replies["zero"]
    assert not ok and "speed must be in (0, 3.0], got 0.0" in str(error)
    assert replies["unchanged"] and run.summary.faults == []
    assert run.summary.final_mode == "unloaded"
