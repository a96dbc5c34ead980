"""``gaitd demo`` prints the hexapod tripod gait from the real controller."""

from __future__ import annotations

import subprocess
import sys

import pytest

from firmware_host.cli import main


def test_demo_prints_the_tripod_gait(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--duration", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "hexapod, tripod gait (Table XI)" in lines[0]
    assert "FL" in lines[1] and "RR" in lines[1]
    rows = [line.split("|") for line in lines[3:]]
    assert len(rows) == 20  # every 0.1 s for 2 s
    for row in rows[5:]:  # amplitude has risen: the two tripods alternate
        flags = [cell.split()[1] for cell in row[1:]]  # FL, ML, RL, FR, MR, RR
        assert flags[0] == flags[2] == flags[4] != flags[1] == flags[3] == flags[5]


def test_demo_runs_as_a_command() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "demo", "--robot", "quadruped",
         "--gait", "trot", "--duration", "0.5"],
        capture_output=True, text=True, check=False, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "quadruped, trot gait" in result.stdout


@pytest.mark.parametrize("argv, message", [
    (["--gait", "gallop"], "unknown gait 'gallop' for the hexapod; known gaits: tripod"),
    (["--duration", "-1"], "--duration must be a positive number"),
    (["--rate", "nan"], "--rate must be a positive number"),
])
def test_demo_refuses_bad_arguments(argv: list[str], message: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", *argv]) == 2
    assert message in capsys.readouterr().out
