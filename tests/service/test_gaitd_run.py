"""`gaitd run` on a description whose ports are a simulated robot's: the robot's own program."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from loopback import free_endpoint
from simrun import pointed_at_sim, tolerant_copy

from firmware_host.description.load import load_description
from firmware_host.recording.reader import RecordingError, read_recording
from firmware_host.simulation import SimulatedRobot


def _torn_recording(path: Path) -> None:
    """A real recording of the quadruped, cut at two thirds as a power loss would. Its
    description rides out a CPU-starved simulator, as the run's own does."""
    whole = path.with_suffix(".whole.mcap")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "firmware_host.cli",
            "sim",
            "--config",
            str(tolerant_copy("quadruped", path.parent.parent)),
            "--duration",
            "1",
            "--no-network",
            "--record",
            str(whole),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    data = whole.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    whole.unlink()


@pytest.mark.slow
def test_gaitd_run_stands_walks_records_and_walks_down_on_sigterm(tmp_path: Path) -> None:
    config = tolerant_copy("hexapod", tmp_path)
    recordings = tmp_path / "recordings"
    recordings.mkdir()
    torn = recordings / "quadruped_earlier.mcap"
    _torn_recording(torn)
    with pytest.raises(RecordingError):
        read_recording(torn)
    with SimulatedRobot(load_description(config)) as robot:
        config.write_text(pointed_at_sim(config.read_text(), robot.endpoints))
        endpoint = free_endpoint()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "firmware_host.cli",
                "run",
                "--config",
                str(config),
                "--listen",
                endpoint,
                "--record",
                str(recordings),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stderr is not None
            deadline = time.monotonic() + 60
            lines = []
            while time.monotonic() < deadline:
                line = proc.stderr.readline()
                lines.append(line)
                if "mode standup -> stand" in line or (not line and proc.poll() is not None):
                    break
            assert "mode standup -> stand" in lines[-1], "".join(lines)
            walk = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "firmware_host.cli",
                    "cmd",
                    "walk",
                    "--json",
                    "--connect",
                    endpoint,
                    "--robot",
                    "hexapod",
                    "--timeout",
                    "10",
                ],
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            assert walk.returncode == 0, walk.stdout + walk.stderr
            assert json.loads(walk.stdout)["state"]["mode"] == "walk"
            time.sleep(2.0)
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=40)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    err = "".join(lines) + err
    assert proc.returncode == 0, err
    assert f"recovered torn recording {torn}" in err  # repaired at start
    assert read_recording(torn).ticks.tick.size > 0
    assert "mode walk -> stopping" in err and "mode rest -> unloaded" in err
    assert "final mode unloaded" in out
    recorded = list(recordings.glob("hexapod_*.mcap"))
    assert len(recorded) == 1, "gaitd run recorded nothing"
    walked = read_recording(recorded[0])
    assert "walk" in walked.ticks.mode and walked.commands[0].verb == "walk"


def test_gaitd_run_with_an_absent_port_fails_clearly(tmp_path: Path) -> None:
    config = tolerant_copy("hexapod", tmp_path)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "firmware_host.cli",
            "run",
            "--config",
            str(config),
            "--no-record",
            "--listen",
            free_endpoint(),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 1
    assert "/dev/gaitd-bus0" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("argv", [["run"], ["run", "--config"]])
def test_gaitd_run_usage_errors(argv: list[str]) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", *argv],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2 and "--config" in result.stderr
