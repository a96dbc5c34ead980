"""An operator on loopback drives running `gaitd sim` robots through the real CLI (issue 6)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from loopback import free_endpoint
from simrun import tolerant_copy

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking


class RunningSim:
    def __init__(self, config: Path, robot_id: str) -> None:
        self.robot_id = robot_id
        self.endpoint = free_endpoint()
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "firmware_host.cli",
                "sim",
                "--config",
                str(config),
                "--duration",
                "300",
                "--listen",
                self.endpoint,
                "--id",
                robot_id,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert self.proc.stderr is not None
        deadline = time.monotonic() + 60
        seen = []
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            seen.append(line)
            if "mode stand -> walk" in line:
                return
            if not line and self.proc.poll() is not None:
                break
        self.stop()
        pytest.fail(f"{robot_id} never walked:\n" + "".join(seen))

    def stop(self) -> tuple[int, str]:
        """SIGTERM; the exit code and everything the robot printed."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, err = self.proc.communicate(timeout=40)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return self.proc.returncode, out + err


def gaitd(*argv: str) -> subprocess.CompletedProcess[str]:
    """Run the operator CLI (``cmd`` with --json, to read its reply); a generous --timeout,
    as discovery is slow on a loaded machine."""
    timeout = [] if "--timeout" in argv else ["--timeout", "10"]
    if argv[0] == "cmd":
        argv = (*argv, "--json")
    return subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", *argv, *timeout],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture
def hexapods(tmp_path: Path) -> Iterator[tuple[RunningSim, RunningSim]]:
    config = tolerant_copy("hexapod", tmp_path)
    first = RunningSim(config, "hexa1")
    try:
        second = RunningSim(config, "hexa2")
    except BaseException:
        first.stop()
        raise
    try:
        yield first, second
    finally:
        ends = [first.stop(), second.stop()]
        assert [code for code, _ in ends] == [0, 0], "\n".join(text for _, text in ends)


def test_operator_walks_the_hexapod_through_every_gait_and_reaches_only_its_robot(
    hexapods: tuple[RunningSim, RunningSim],
) -> None:
    one, two = hexapods
    both = ["--connect", one.endpoint, "--connect", two.endpoint]
    listed = gaitd("list", *both, "--timeout", "5")
    assert listed.returncode == 0, listed.stderr
    assert set(listed.stdout.split()) == {"hexa1", "hexa2"}

    for gait in ("tetrapod", "wave", "tripod"):
        reply = gaitd("cmd", "gait", gait, "--robot", "hexa1", *both)
        assert reply.returncode == 0, reply.stderr
        body = json.loads(reply.stdout)
        assert body["ok"] is True and body["state"]["gait"] == gait
        assert body["state"]["mode"] == "walk" and isinstance(body["tick"], int)
        time.sleep(1.0)
    moved = gaitd("cmd", "gait", "wave", "--robot", "hexa1", *both)
    assert json.loads(moved.stdout)["state"]["gait"] == "wave"

    untouched = gaitd("cmd", "status", "--robot", "hexa2", *both)
    assert json.loads(untouched.stdout)["state"]["gait"] == "tripod"

    refused = gaitd("cmd", "gait", "trott", "--robot", "hexa1", *both)
    assert refused.returncode == 1
    assert "unknown gait 'trott'; known: tripod, tetrapod, wave" in refused.stdout + refused.stderr
    after = gaitd("cmd", "status", "--robot", "hexa1", *both)
    assert json.loads(after.stdout)["state"]["gait"] == "wave"  # the refusal changed nothing

    assert gaitd("cmd", "estop", "--robot", "hexa1", *both).returncode == 0
    blocked = gaitd("cmd", "walk", "--robot", "hexa1", *both)
    assert blocked.returncode == 1 and "clear" in blocked.stdout + blocked.stderr
    assert gaitd("cmd", "clear", "--robot", "hexa1", *both).returncode == 0

    watched = gaitd("watch", "--once", "--robot", "hexa2", "--connect", two.endpoint)
    assert watched.returncode == 0, watched.stderr
    assert "hexa2" in watched.stdout and "tripod" in watched.stdout


def test_a_flood_of_commands_is_answered_and_the_robot_walks_on(tmp_path: Path) -> None:
    robot = RunningSim(tolerant_copy("hexapod", tmp_path), "hexapod")
    try:
        flood = subprocess.run(
            [
                sys.executable,
                str(Path(__file__).parents[1] / "link" / "flood_sender.py"),
                robot.endpoint,
                "hexapod",
                "1000",
                "5",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert flood.returncode == 0, flood.stderr
        report = json.loads(flood.stdout)
        assert report["sent"] == 5000 and report["not_one_reply"] == 0, report
        assert report["acks"] > 0
        assert report["acks"] + sum(report["errors"].values()) == 5000
        status = gaitd("cmd", "status", "--connect", robot.endpoint)
        assert json.loads(status.stdout)["state"]["mode"] == "walk"
    finally:
        code, text = robot.stop()
    assert code == 0, text
    assert "final mode unloaded" in text and "faults: none" in text
