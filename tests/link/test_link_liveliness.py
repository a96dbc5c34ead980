"""Liveliness and fleets: ``alive`` goes and comes back across a robot restart, two robots
with different ids, clean shutdown (issue 6, "Security and fleets", "Tests")."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
from linkrig import SPEC, TestRobot
from loopback import free_port

from firmware_host.cli import main
from firmware_host.link import LinkConfig, LinkOpenError, OperatorLink, RobotLink, RobotView


def poll_until(poll: Callable[[], RobotView], done: Callable[[RobotView], bool],
               timeout: float) -> RobotView:
    deadline = time.monotonic() + timeout
    view = poll()
    while not done(view) and time.monotonic() < deadline:
        time.sleep(0.02)
        view = poll()
    return view


def test_watcher_sees_alive_go_and_come_back_across_a_restart(
    robots: Callable[..., TestRobot], operators: Callable[..., OperatorLink]
) -> None:
    port = free_port()
    first = robots("hexapod", port=port)
    operator = operators(first.endpoint)
    feed = operator.feed("hexapod", ("loop",))
    try:
        view = poll_until(feed.poll, lambda v: v.alive and "loop" in v.telemetry, 3)
        assert view.alive and view.events[0][0] == "alive"
        assert operator.command("hexapod", "gait", {"gait": "wave"}, timeout=3).ok

        first.close()
        view = poll_until(feed.poll, lambda v: not v.alive, 3)
        assert [kind for kind, _ in view.events] == ["alive", "gone"]
        assert operator.alive(timeout=0.5) == []

        second = robots("hexapod", port=port)
        view = poll_until(feed.poll, lambda v: v.alive, 10)
        assert [kind for kind, _ in view.events] == ["alive", "gone", "alive"]
        gone_for = view.events[2][1] - view.events[1][1]
        view.status = None
        view = poll_until(feed.poll, lambda v: v.status is not None, 3)
        assert view.status is not None and view.status["gait"] == "tripod"  # a fresh robot
        assert operator.command("hexapod", "stand", {}, timeout=3).ok  # and it obeys again
        assert second.snapshot()["state"]["mode"] == "stand"
        print(f"\nalive came back {gone_for:.2f} s after the robot went away")
    finally:
        feed.close()


def test_two_robots_are_listed_and_a_command_reaches_only_its_robot(
    robots: Callable[..., TestRobot], operators: Callable[..., OperatorLink],
    capsys: pytest.CaptureFixture[str],
) -> None:
    hexapod = robots("hexapod")
    quadruped = robots("quadruped")
    endpoints = ["--connect", hexapod.endpoint, "--connect", quadruped.endpoint]
    assert main(["list", *endpoints]) == 0
    assert capsys.readouterr().out.split() == ["hexapod", "quadruped"]

    assert main(["cmd", "walk", "--robot", "quadruped", *endpoints]) == 0
    assert quadruped.snapshot()["state"]["mode"] == "walk"
    assert hexapod.snapshot()["state"]["mode"] == "rest"
    assert hexapod.snapshot()["applied"] == [] and hexapod.link.counters.commands == 0
    assert main(["cmd", "stop", *endpoints]) == 2  # two robots alive: which one?
    assert "several robots are alive (hexapod, quadruped)" in capsys.readouterr().err


def test_open_on_a_busy_endpoint_fails_clearly_and_close_does_not_hang(
    robot: TestRobot,
) -> None:
    config = LinkConfig.from_description({"listen": [robot.endpoint]}, "other")
    with pytest.raises(LinkOpenError, match=f"robot 'other' .*listen {robot.endpoint}"):
        RobotLink.open(config, SPEC)
    link = RobotLink.open(LinkConfig.from_description(
        {"listen": [f"tcp/127.0.0.1:{free_port()}"]}, "other"), SPEC)
    started = time.monotonic()
    link.close()
    link.close()  # idempotent
    assert time.monotonic() - started < 1.0
