"""The dead-man lease: walking stops unless commands keep coming (issue 6, "Dead-man")."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest
from linkrig import TestRobot

from firmware_host.cli import main
from firmware_host.link import OperatorLink
from firmware_host.link.lease import CommandLease


def test_lease_runs_out_once_and_is_renewed_by_any_accepted_command() -> None:
    lease = CommandLease()
    lease.accepted("walk", {"lease": 1.0}, now=10.0)
    assert lease.deadline == 11.0
    assert not lease.expired(10.9)
    lease.accepted("speed", {"speed": 0.5}, now=10.8)
    assert not lease.expired(11.5)
    assert lease.expired(11.8)
    assert not lease.expired(12.0) and not lease.active


@pytest.mark.parametrize("verb", ["stand", "stop", "rest", "estop"])
def test_stopping_ends_the_lease(verb: str) -> None:
    lease = CommandLease()
    lease.accepted("walk", {"lease": 0.5}, now=0.0)
    lease.accepted(verb, {}, now=0.1)
    assert not lease.expired(100.0)


def test_walk_without_lease_never_expires_and_replaces_a_lease() -> None:
    lease = CommandLease()
    lease.accepted("walk", {"lease": 0.5}, now=0.0)
    lease.accepted("walk", {}, now=0.1)
    assert not lease.active and not lease.expired(100.0)


def wait_for(predicate: object, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


def test_robot_stands_when_the_operator_stops_renewing(
    robot: TestRobot, operator: OperatorLink
) -> None:
    assert operator.command("hexapod", "walk", {"lease": 0.4}, timeout=3).ok
    for _ in range(6):  # renewed for 0.9 s: twice the lease
        time.sleep(0.15)
        assert operator.command("hexapod", "renew", {}, timeout=3).ok
        assert robot.snapshot()["state"]["mode"] == "walk"
    assert wait_for(lambda: robot.snapshot()["state"]["mode"] == "stand", timeout=3)
    assert robot.lease_expiries == 1


def test_refused_commands_do_not_renew_the_lease(
    robot: TestRobot, operator: OperatorLink
) -> None:
    assert operator.command("hexapod", "walk", {"lease": 0.3}, timeout=3).ok
    started = time.monotonic()
    while time.monotonic() - started < 0.6:
        assert not operator.command("hexapod", "speed", {"speed": 99}, timeout=3).ok
        time.sleep(0.05)
    assert robot.snapshot()["state"]["mode"] == "stand"
    assert robot.lease_expiries == 1


def hold(robot: TestRobot, lease: float) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "firmware_host.cli", "cmd", "walk", f"lease={lease}", "--hold",
         "--json", "--connect", robot.endpoint],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


@pytest.mark.slow
def test_cmd_hold_renews_until_ctrl_c_then_stops(robot: TestRobot) -> None:
    process = hold(robot, 0.5)
    try:
        assert wait_for(lambda: robot.snapshot()["state"]["mode"] == "walk", timeout=20)
        renewals = robot.link.counters.commands
        time.sleep(1.5)  # three leases
        assert robot.snapshot()["state"]["mode"] == "walk"
        assert robot.link.counters.commands >= renewals + 5
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=10)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 0, err
    assert json.loads(out.splitlines()[-1])["state"]["mode"] == "stand"
    assert robot.lease_expiries == 0


@pytest.mark.slow
def test_robot_stands_when_the_holding_operator_dies(robot: TestRobot) -> None:
    process = hold(robot, 0.5)
    try:
        assert wait_for(lambda: robot.snapshot()["state"]["mode"] == "walk", timeout=20)
        time.sleep(0.6)
        process.kill()  # no stop is sent: only the lease can stop the robot
        process.wait()
        assert wait_for(lambda: robot.snapshot()["state"]["mode"] == "stand", timeout=2)
        assert robot.lease_expiries == 1
    finally:
        process.kill()
        process.communicate()


def test_hold_needs_a_walk_with_a_lease(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cmd", "walk", "--hold"]) == 2
    assert "--hold needs a walk with a lease" in capsys.readouterr().err
