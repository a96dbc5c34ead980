"""``gaitd cmd``, ``gaitd watch`` and ``gaitd list`` against a running test robot."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
from linkrig import TestRobot
from loopback import free_port

from firmware_host.cli import main
from firmware_host.link import RobotView
from firmware_host.verbs.cmd import build_arguments
from firmware_host.verbs.watch import render

Capture = pytest.CaptureFixture[str]


def cli(robot: TestRobot, *argv: str) -> int:
    return main([*argv, "--connect", robot.endpoint])


def test_cmd_prints_one_line_per_ack_and_exits_zero(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "cmd", "gait", "wave") == 0  # the only robot alive is chosen
    out = capsys.readouterr().out
    assert re.fullmatch(
        r"hexapod: ok at tick \d+: mode rest, gait wave, speed 1x, amplitude 1x, "
        r"heading \+0\.00 rad; faults: none\n", out), out
    assert cli(robot, "cmd", "speed", "speed=0.5", "--robot", "hexapod") == 0
    assert ", speed 0.5x, " in capsys.readouterr().out
    assert cli(robot, "cmd", "heading", "--args", '{"heading": -0.25}') == 0
    assert "heading -0.25 rad; faults: none" in capsys.readouterr().out
    assert cli(robot, "cmd", "walk", "gait=tetrapod", "speed=1.5", "lease=30") == 0
    state = robot.snapshot()["state"]
    assert (state["mode"], state["gait"], state["speed"]) == ("walk", "tetrapod", 1.5)


def test_cmd_json_prints_the_reply_as_utf8_json(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "cmd", "gait", "wave", "--json") == 0
    body = json.loads(capsys.readouterr().out)
    assert body["ok"] is True and body["state"]["gait"] == "wave"
    assert cli(robot, "cmd", "gait", "gait=wavé", "--json") == 1
    out, err = capsys.readouterr()
    assert "'wavé'" in out and "\\u" not in out  # real UTF-8, no \u escapes
    assert json.loads(out)["ok"] is False and err == ""


def test_cmd_prints_the_refusal_and_exits_one(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "cmd", "gait", "gait=trott", "--robot", "hexapod") == 1
    out, err = capsys.readouterr()
    assert out == ""
    assert err == ("gaitd cmd: hexapod refused 'gait': unknown gait 'trott'; "
                   "known: tripod, tetrapod, wave\n")
    assert cli(robot, "cmd", "gait", "tripd") == 1
    assert capsys.readouterr().err.endswith("wave; did you mean 'tripod'?\n")
    assert cli(robot, "cmd", "speed", "NaN") == 1  # refused by the robot, not the CLI
    assert "NaN is not allowed" in capsys.readouterr().err
    assert robot.snapshot()["applied"] == []


@pytest.mark.parametrize(("argv", "message"), [
    (["speed", "0.5", "speed=0.6"], "field 'speed' is given twice"),
    (["stop", "now"], "argument 'now' must be key=value"),
    (["speed", "=1"], "has no key before '='"),
    (["speed", "--args", "[1]"], "--args must be a JSON object"),
    (["speed", "--args", "{speed"], "--args is not valid JSON"),
    (["gait/x"], "verb 'gait/x' is not a valid key segment"),
])
def test_cmd_usage_errors_exit_two_and_send_nothing(
    robot: TestRobot, capsys: Capture, argv: list[str], message: str
) -> None:
    assert cli(robot, "cmd", *argv) == 2
    assert message in capsys.readouterr().err
    assert robot.link.counters.commands == robot.link.counters.refused == 0


def test_cmd_without_an_answer_exits_three(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "cmd", "stop", "--robot", "quadruped", "--timeout", "0.5") == 3
    assert "robot 'quadruped' is not alive on the network (alive: hexapod)" in (
        capsys.readouterr().err)
    nobody = f"tcp/127.0.0.1:{free_port()}"
    assert main(["cmd", "stop", "--connect", nobody]) == 3
    assert f"no robot reachable at {nobody}" in capsys.readouterr().err


def test_argument_values_read_as_json_when_they_parse() -> None:
    assert build_arguments("walk", ["lease=2"], None) == {"lease": 2}
    assert build_arguments("gait", ["trot"], None) == {"gait": "trot"}
    assert build_arguments("gait", ['gait="2"'], None) == {"gait": "2"}
    assert build_arguments("speed", [], '{"speed": 1.5}') == {"speed": 1.5}


def test_list_prints_alive_robots(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "list") == 0
    assert capsys.readouterr().out == "hexapod\n"
    assert cli(robot, "list", "--robot", "quadruped") == 3


def test_watch_once_shows_mode_gait_attitude_legs_loop_and_faults(
    robot: TestRobot, capsys: Capture
) -> None:
    assert cli(robot, "cmd", "walk") == 0
    capsys.readouterr()
    assert cli(robot, "watch", "--once", "--robot", "hexapod") == 0
    frame = capsys.readouterr().out
    assert frame.startswith("hexapod  ALIVE  tick ")
    assert "mode walk  gait tripod" in frame
    assert "command   speed 1.00x  amplitude 1.00x  heading +0.0°" in frame
    assert "attitude  roll +0.6°  pitch -1.1°  yaw +17.2°" in frame
    assert "leg            FL     ML     RL     FR     MR     RR" in frame
    assert "phase °" in frame and "support" in frame
    assert "loop      rate_hz 250  lateness_us p50" in frame and "overruns 0" in frame
    assert "faults    none" in frame


def test_watch_count_prints_that_many_frames(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "watch", "--count", "3", "--period", "0.05") == 0
    assert capsys.readouterr().out.count("hexapod  ALIVE") == 3


def test_watch_of_a_silent_robot_exits_three(robot: TestRobot, capsys: Capture) -> None:
    assert cli(robot, "watch", "--once", "--robot", "ghost", "--timeout", "0.5") == 3
    assert "nothing from robot 'ghost' within 0.5 s" in capsys.readouterr().err
    assert cli(robot, "watch", "--count", "0") == 2


def test_gaitd_cmd_as_a_process_exits_with_the_reply(robot: TestRobot) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "cmd", "stand", "--json",
         "--connect", robot.endpoint],
        capture_output=True, text=True, timeout=30, check=False,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["state"]["mode"] == "stand"


def test_watch_renders_the_flat_payloads_too() -> None:
    view = RobotView("quadruped", alive=True, events=[("alive", 0.0)])
    view.status = {"mode": "walk", "gait": "trot", "speed": 0.8, "amplitude": 1.0,
                   "heading": 0.0, "faults": ["FL_knee silent"]}
    view.telemetry = {
        "imu": {"tick": 41, "roll": 0.1, "pitch": 0.0, "yaw": -0.2, "stale": True},
        "cpg": {"tick": 42, "leg": ["FL", "RR", "FR", "RL"], "phase": [0.0, 7.0, 1.0, 2.0],
                "support": [True, False, True, False]},
        "loop": {"tick": 40, "ticks": 250, "lateness_p99_us": 310.5},
    }
    frame = render(view, now=1.0)
    assert frame.splitlines()[0] == "quadruped  ALIVE  tick 42  mode walk  gait trot"
    assert "command   speed 0.80x  amplitude 1.00x  heading +0.0°" in frame
    assert "attitude  roll +5.7°  pitch +0.0°  yaw -11.5°  (stale)" in frame
    assert "phase °         0     41     57    115" in frame  # wrapped to [0, 360)
    assert "support         #      .      #      ." in frame
    assert "loop      ticks 250  late p99 310 µs" in frame
    assert "faults    FL_knee silent" in frame
