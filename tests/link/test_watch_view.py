"""``gaitd watch`` reads at a glance and keeps up with the robot (issue 14): units and
rounding, the e-stop's reason second, per-joint health, and a robot that restarts or is
replaced under another id picked up (real RobotLinks on loopback)."""

from __future__ import annotations

import time
from collections.abc import Callable

from linkrig import TestRobot
from loopback import free_port

from firmware_host.link import OperatorLink, RobotView
from firmware_host.verbs.watch import Watched, render


def _view(**status: object) -> RobotView:
    view = RobotView("hexapod", alive=True, events=[("alive", 0.0)])
    view.status = {"mode": "walk", "gait": "tripod",
                   "command": {"speed": 0.8, "amplitude": 1.0, "heading": 0.5}, "faults": [],
                   **status}
    view.telemetry = {
        "imu": {"tick": 7, "attitude": {"roll": 0.01, "pitch": -0.0204, "yaw": 0.3,
                                        "stale": False}},
        "cpg": {"tick": 8, "leg": ["FL", "FR"], "phase": [0.0, 3.14159265], "support": [1, 0]},
        "loop": {"tick": 9, "ticks": 50, "overruns": 0, "skipped": 0,
                 "lateness_p50_us": 41.96, "lateness_p99_us": 310.5, "lateness_max_us": 1200.2,
                 "work_p50_us": 800.4, "work_p99_us": 1500.0, "work_max_us": 2100.9,
                 "overruns_total": 3},
    }
    return view


def test_values_carry_units_and_are_rounded() -> None:
    frame = render(_view(), now=1.0).splitlines()
    assert frame[0] == "hexapod  ALIVE  tick 9  mode walk  gait tripod"
    assert frame[1] == "command   speed 0.80x  amplitude 1.00x  heading +28.6°"
    assert frame[2] == "attitude  roll +0.6°  pitch -1.2°  yaw +17.2°"
    assert frame[4] == "phase °         0    180"
    assert frame[6] == ("loop      ticks 50  overruns 0  skipped 0  late p50 42 µs  "
                        "late p99 310 µs  late max 1200 µs  work p50 800 µs  work p99 1500 µs  "
                        "work max 2101 µs  overruns in all 3")
    assert frame[7] == "faults    none"


def test_the_estop_reason_comes_right_under_the_header() -> None:
    since = time.mktime((2026, 12, 17, 12, 3, 4, 0, 0, -1))
    fault = {"joint": "FL_knee", "reason": "no reply for 0.104 s", "since": since}
    frame = render(_view(mode="estop", faults=[fault]), now=1.0).splitlines()
    assert frame[1] == ("E-STOP    FL_knee: no reply for 0.104 s (since 12:03:04)  "
                        "('gaitd cmd clear' once it is safe)")
    assert not any(line.startswith("faults") for line in frame)  # said once, at the top
    operator_estop = render(_view(mode="estop"), now=1.0).splitlines()
    assert operator_estop[1].startswith("E-STOP    an operator's estop")


def test_per_joint_health_shows_temperature_supply_and_missed_replies() -> None:
    view = _view()
    view.telemetry["health"] = {
        "tick": 9, "name": ["FL_thigh", "FL_knee"], "temperature_c": [41.0, None],
        "voltage_v": [11.96, None], "missed": [0, 17], "responding": [True, False]}
    frame = render(view, now=1.0).splitlines()
    at = frame.index("joint     " + "FL_thigh".rjust(9) + "FL_knee".rjust(9))
    assert frame[at + 1:at + 5] == [
        "temp °C   " + "41".rjust(9) + "-".rjust(9),
        "supply V  " + "12.0".rjust(9) + "-".rjust(9),
        "missed    " + "0".rjust(9) + "17".rjust(9),
        "NO REPLY  FL_knee",
    ]


def _poll_until(watched: Watched, done: Callable[[RobotView], bool], timeout: float
                ) -> RobotView:
    deadline = time.monotonic() + timeout
    view = watched.poll()
    while not done(view) and time.monotonic() < deadline:
        time.sleep(0.02)
        view = watched.poll()
    return view


def test_a_restarted_robot_is_shown_afresh(
    robots: Callable[..., TestRobot], operators: Callable[..., OperatorLink]
) -> None:
    port = free_port()
    first = robots("hexapod", port=port)
    watched = Watched(operators(first.endpoint), "hexapod", follow=False)
    try:
        view = _poll_until(watched, lambda v: v.telemetry.get("imu", {}).get("tick", 0) > 100,
                           10)
        assert view.telemetry["imu"]["tick"] > 100
        assert "cpg" in view.telemetry
        first.close()
        robots("hexapod", port=port, table={"telemetry": {"cpg": 0}})  # sends no cpg
        view = _poll_until(watched, lambda v: watched.restarts == 1 and "loop" in v.telemetry,
                           15)
        assert watched.restarts == 1 and view.alive
        assert "cpg" not in view.telemetry  # nothing of the old run stays on screen
        assert "(went away 1x, restarted 1x)" in render(view, time.monotonic(),
                                                        restarts=watched.restarts)
    finally:
        watched.close()


def test_without_robot_the_watch_follows_the_robot_that_replaced_it(
    robots: Callable[..., TestRobot], operators: Callable[..., OperatorLink]
) -> None:
    port = free_port()
    first = robots("hexapod", port=port)
    watched = Watched(operators(first.endpoint), "hexapod", follow=True)
    try:
        assert _poll_until(watched, lambda v: v.alive, 10).alive
        first.close()
        robots("hexapod-b", port=port)
        view = _poll_until(watched, lambda v: v.robot == "hexapod-b" and v.status is not None,
                           20)
        assert view.robot == "hexapod-b" and watched.replaced == ["hexapod"]
        assert render(view, time.monotonic(), replaced=("hexapod",)).startswith(
            "hexapod-b  ALIVE  (was hexapod)")
    finally:
        watched.close()
