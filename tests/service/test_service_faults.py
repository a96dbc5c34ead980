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


def test_silent_motor_mid_walk_estops_within_the_bound_and_the_loop_runs_on() -> None:
    silence_s = 0.5  # the rule is tested, not a number: long enough for a loaded machine
    description = shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=silence_s))
    marks: dict[str, Any] = {"longest_gap": 0.0}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if "last" in marks:
            marks["longest_gap"] = max(marks["longest_gap"], service.now - marks["last"])
        marks["last"] = service.now
        if service.mode.value == "walk" and "injected" not in marks and service.t > 3.0:
            robot.request("inject", bus="leg2", fault="silent", can_id=3, silent=True)
            marks["injected"] = service.tick
        if service.mode.value == "estop" and "estop" not in marks:
            marks["estop"] = service.tick

    run = run_sim(description, duration=5.0, script=walk_when_standing("walk"), during=during)
    assert "injected" in marks and marks["estop"] > marks["injected"]
    [fault] = run.summary.faults
    assert fault.startswith("RL_knee: no reply for ")
    # The rule fires at the first collect after the silence passed the bound.
    silent_for = float(fault.split()[-2])
    assert silence_s < silent_for <= silence_s + marks["longest_gap"] + 1e-3
    # estop holds: the loop went on ticking to the end of the run, then walked down
    assert run.summary.ticks > marks["estop"] + 100
    assert any(line == f"estop: {fault}" for _, _, line in run.log)


def test_quiet_imu_turns_feedback_off_and_walking_continues() -> None:
    description = shipped("hexapod")
    marks: dict[str, Any] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and "quiet" not in marks and service.t > 3.0:
            robot.request("inject", bus="imu", fault="quiet")
            marks["quiet"] = service.t
        if "quiet" in marks and "resumed" not in marks and service.t > marks["quiet"] + 1.0:
            marks["mode_while_quiet"] = service.mode.value
            robot.request("inject", bus="imu", fault="resume")
            marks["resumed"] = service.t

    run = run_sim(description, duration=6.0, script=walk_when_standing("tripod"), during=during)
    assert marks["mode_while_quiet"] == "walk"
    messages = [m for _, _, m in run.log]
    assert any(m.startswith("imu: no attitude for ") and m.endswith("; feedback off, walking on")
               for m in messages)
    assert "imu: attitude back; feedback on" in messages
    assert run.summary.faults == []


def test_overrun_burst_raises_a_warning() -> None:
    description = shipped("quadruped")

    def during(robot: SimulatedRobot, service: Service) -> None:
        if 3.0 < service.t < 3.3:
            time.sleep(2.5 * service.period)  # a tick that overruns its deadline

    run = run_sim(description, duration=5.0, script=walk_when_standing("walk"), during=during)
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

    run = run_sim(description, duration=3.0, script=walk_when_standing("walk"), during=during)
    ok, _, error = replies["zero"]
    assert not ok and "speed must be in (0, 3.0], got 0.0" in str(error)
    assert replies["unchanged"] and run.summary.faults == []
    assert run.summary.final_mode == "unloaded"
