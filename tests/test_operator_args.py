"""Bad arguments and descriptions are refused before anything is opened, with exit 2 and
one line that says what would work (issue 14, "The operator's rough edges")."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from loopback import free_endpoint

from firmware_host.cli import main
from firmware_host.description.load import shipped_description_path

HEXAPOD = shipped_description_path("hexapod").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--gait", "moonwalk"],
         "gaitd sim: --gait: unknown gait 'moonwalk'; known gaits: tripod, tetrapod, wave"),
        (["--gait", "tripd"], "known gaits: tripod, tetrapod, wave; did you mean 'tripod'?"),
        (["--robot", "quadruped", "--gait", "tripod"], "known gaits: walk, trot"),
        (["--duration", "0"], "gaitd sim: --duration: 0 is not a positive number of seconds"),
        (["--duration", "nan"], "--duration: nan is not a positive number of seconds"),
        (["--rate", "5000"], "--rate: 5000 is outside [1, 2000] Hz"),
        (["--terrain", "rough"], "gaitd sim: --terrain rough needs --physics"),
        (["--listen", "tcp/127.0.0.1:nope"], "endpoint 'tcp/127.0.0.1:nope' needs <host>:<port>"),
        (["--record", "/dev/null/run.mcap"], "--record: cannot write under /dev/null"),
    ],
)
def test_sim_refuses_a_bad_argument_before_opening_a_device(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "--duration", "1", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1, err  # no stand-up, no device started


def test_sim_refuses_a_record_target_that_is_a_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "x.mcap"
    folder.mkdir()
    assert main(["sim", "--record", str(folder)]) == 2
    assert f"--record: {folder} is a directory, not a .mcap file" in capsys.readouterr().err


def _check(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    path = tmp_path / "my_robot.toml"
    path.write_text(text)
    assert main(["check-config", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err.strip()


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('default_gait = "tripod"', 'default_gait = "tripd"',
         'robot.default_gait: "tripd" is not one of: tripod, tetrapod, wave; '
         'did you mean "tripod"?'),
        ("rate_hz = 50.0", "rate_hz = 50.0\nstandup_second = 2",
         "robot.standup_second: unknown key; known keys here: default_gait, id, kind, rate_hz, "
         "standup_seconds; did you mean standup_seconds?"),
        ('role = "thigh"', 'role = "thihg"',
         'joints[0].role: "thihg" is not one of: hip, thigh, knee, ankle; did you mean "thigh"?'),
        ("[feedback.tripod]", "[feedback.tripd]",
         "feedback.tripd: unknown gait; known gaits: tripod, tetrapod, wave; "
         "did you mean tripod?"),
        ("rate_hz = 50.0", "rate_hz = { hz = 50 }",
         "robot.rate_hz: expected a number, got { hz = 50 }"),
        ("priority = 80", 'priority = 80\nlock_memory = "yes"',
         'realtime.lock_memory: expected true or false, got "yes"'),
        ("mounting = [0.0, 0.0, 0.0]", 'mounting = [0.0, "up"]',
         'imu.mounting: expected a list of 3 finite numbers, got [0.0, "up"]'),
    ],
)
def test_check_config_suggests_and_prints_values_as_toml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, message: str
) -> None:
    assert old in HEXAPOD
    err = _check(tmp_path, HEXAPOD.replace(old, new, 1), capsys)
    assert err == f"gaitd check-config: {tmp_path / 'my_robot.toml'}: {message}"


def test_check_config_names_both_joints_of_a_duplicated_id(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The second joint of the file (FL_knee, id 2) takes the first one's id (FL_thigh, 1).
    second = [m.start() for m in re.finditer(r"^id = \d+$", HEXAPOD, re.M)][1]
    assert HEXAPOD[second:].startswith("id = 2\n")
    text = HEXAPOD[:second] + "id = 1\n" + HEXAPOD[second + len("id = 2\n"):]
    err = _check(tmp_path, text, capsys)
    assert err.endswith(
        "buses.bus0: device id 1 is used twice: by 'FL_thigh' (joints[0]) and "
        "'FL_knee' (joints[1])"
    )


@pytest.mark.slow  # python-can's socketcand client retries its connect for 10 s
def test_python_can_warnings_do_not_reach_stderr(tmp_path: Path) -> None:
    text = shipped_description_path("quadruped").read_text()
    old = 'interface = "socketcan"\nchannel = "gaitd-can0"\n'
    assert old in text
    closed = ('interface = "socketcand"\nchannel = "can0"\n'
              '[buses.leg0.options]\nhost = "127.0.0.1"\nport = 9\n')
    path = tmp_path / "q.toml"
    path.write_text(text.replace(old, closed, 1))
    # A port of its own and no recording: the shipped 7447 may be a `gaitd sim` running
    # beside the tests (it was, and this failed on "Address already in use").
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "run", "--config", str(path),
         "--listen", free_endpoint(), "--no-record"],
        capture_output=True, text=True, timeout=90, check=False,
    )
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "gaitd run: bus leg0: cannot open CAN socketcand:can0: connect_to_server: Failed to "
        "connect server for 10000 ms"
    ]


def test_a_port_in_use_says_how_to_pick_another(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["sim", "--listen", f"tcp/127.0.0.1:{port}"]) == 1
    err = capsys.readouterr().err.strip()
    assert "Address already in use" in err and len(err.splitlines()) == 1
    assert err.endswith(
        f"; another program (a second gaitd?) listens there: pick another port with "
        f"--listen tcp/127.0.0.1:{port + 1}, and give operators --connect tcp/127.0.0.1:{port + 1}"
    )
