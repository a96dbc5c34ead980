"""SIGTERM during an e-stop (issue 11 item 9): with every joint still answering and held
(an operator's e-stop), the service crouches to the rest pose before unloading; with a
joint lost it cannot steer the robot down and unloads where the joints are."""

from __future__ import annotations

import os
import signal
from typing import Any

import numpy as np
import pytest
from simrun import run_sim, shipped

from firmware_host.description.model import FaultPolicy
from firmware_host.service import Service, walk_when_standing
from firmware_host.simulation import SimulatedRobot


def _estop_then_sigterm(inject: bool) -> Any:
    def during(robot: SimulatedRobot, service: Service) -> dict[str, float] | None:
        if service.mode.value == "walk" and service.t > 1.0 and "estop_t" not in marks:
            if inject:
                robot.request("inject", bus="leg2", fault="silent", can_id=3, silent=True)
            else:
                assert service.command("estop", {})[0]
            marks["estop_t"] = service.t
        elif "estop_t" in marks and "term_t" not in marks and service.t > marks["estop_t"] + 0.5:
            assert service.mode.value == "estop"
            marks["term_t"] = service.t
            os.kill(os.getpid(), signal.SIGTERM)
        return None

    marks: dict[str, float] = {}
    # A joint is lost after 0.16 s (40 ticks) of silence when one is injected; otherwise
    # the shipped() policy rides out a starved simulator: the subject here is shutdown.
    description = (
        shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=0.16))
        if inject
        else shipped("quadruped")
    )
    run = run_sim(description, duration=60.0, script=walk_when_standing("walk"), during=during)
    assert "term_t" in marks, (run.modes, run.log)
    # Not asserted: that every motor reads limp afterwards. The last frames to an MIT bus
    # can be lost when its socketcand link closes (seen once in ~10 runs, on any walk-down).
    return run


@pytest.mark.slow
def test_sigterm_in_an_operators_estop_crouches_to_rest_then_unloads() -> None:
    run = _estop_then_sigterm(inject=False)
    modes = [m for _, m in run.modes]
    assert modes[modes.index("estop") :] == ["estop", "rest"]  # the last tick unloads
    assert run.summary.final_mode == "unloaded"
    rest = np.array([j.rest for j in run.description.joints])
    assert np.allclose(run.joints[-1], rest, atol=0.02), "did not crouch to the rest pose"
    assert any("crouching to the rest pose" in m for _, _, m in run.log)


@pytest.mark.slow
def test_sigterm_in_an_estop_with_a_joint_lost_unloads_where_the_joints_are() -> None:
    run = _estop_then_sigterm(inject=True)
    modes = [m for _, m in run.modes]
    assert modes[modes.index("estop") :] == ["estop"]
    assert run.summary.final_mode == "estop"
    assert len(run.summary.faults) == 1
    assert run.summary.faults[0].startswith("RL_knee: no reply for ")
    rest = np.array([j.rest for j in run.description.joints])
    assert not np.allclose(run.joints[-1], rest, atol=0.02)
