"""Ctrl-C on ``gaitd sim`` (issue 11 item 4): the terminal's SIGINT reaches the whole
foreground process group; only the service acts on it. It walks the robot down and records
that, and the children (simulated robot, recorder) are stopped after, by the service."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from simrun import run_sim, shipped, tolerant_copy

from firmware_host.description.load import load_description
from firmware_host.recording.reader import read_recording
from firmware_host.service import Service, walk_when_standing
from firmware_host.simulation import SimulatedRobot


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found.update(int(p) for p in (task / "children").read_text().split())
        except OSError:
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _walk_down_modes(modes: tuple[str, ...]) -> list[str]:
    """The distinct modes from the first ``walk`` on, in order."""
    after = modes[modes.index("walk") :]
    return [m for m, _ in itertools.groupby(after)]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_ctrl_c_to_the_process_group_walks_down_records_it_and_exits_zero(
    robot: str, tmp_path: Path
) -> None:
    config = tolerant_copy(robot, tmp_path)
    record = tmp_path / "run.mcap"
    command = [sys.executable, "-m", "firmware_host.cli", "sim", "--config", str(config),
               "--duration", "120", "--no-network", "--record", str(record)]
    # A session of its own, as a shell gives a job: the group a terminal's Ctrl-C reaches.
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    children: set[int] = set()
    try:
        assert proc.stderr is not None
        seen = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            seen.append(line)
            if "mode stand -> walk" in line or not line:
                break
        assert "mode stand -> walk" in seen[-1], "never started walking:\n" + "".join(seen)
        time.sleep(1.0)
        children = _children(proc.pid)
        assert len(children) >= 2  # the simulated robot and the recorder, at least
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    err = "".join(seen) + err
    assert proc.returncode == 0, err
    for trouble in ("Traceback", "KeyboardInterrupt", "Input/output error", "estop"):
        assert trouble not in err, err
    assert "SIGINT received: stop, stand, rest, unload" in err
    assert "final mode unloaded  faults: none" in out
    recording = read_recording(record)
    assert _walk_down_modes(recording.ticks.mode) == ["walk", "stopping", "stand", "rest",
                                                     "unloaded"]
    deadline = time.monotonic() + 10
    while any(_alive(c) for c in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [c for c in children if _alive(c)], "children outlived gaitd sim"


def test_the_simulated_robot_is_out_of_the_terminals_reach_and_raised(tmp_path: Path) -> None:
    description = load_description(tolerant_copy("hexapod", tmp_path))
    with SimulatedRobot(description) as robot:
        (pid,) = robot.device_pids
        assert os.getpgid(pid) == pid != os.getpgrp()
        status = dict(
            line.split(":\t", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
        )
        ignored, blocked = int(status["SigIgn"], 16), int(status["SigBlk"], 16)
        sigint = 1 << (signal.SIGINT - 1)
        assert ignored & sigint and not blocked & sigint
        threads = [int(t.name) for t in Path(f"/proc/{pid}/task").iterdir()]
        assert len(threads) > 3  # the device threads, every one of them raised
        if _fifo_permitted():
            expected = f"SCHED_FIFO {(description.realtime.priority or 0) - 1}"
            assert robot.device_priority == expected
            assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in threads)


def _fifo_permitted() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.slow
def test_the_signal_handler_only_sets_a_flag_and_the_next_tick_acts() -> None:
    marks: dict[str, float] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and "t" not in marks:
            lines = len(service.links.log_lines)
            os.kill(os.getpid(), signal.SIGINT)  # the handler runs before kill returns here
            marks.update(t=service.t, logged_in_handler=len(service.links.log_lines) - lines)

    run = run_sim(shipped("hexapod"), duration=30.0, script=walk_when_standing("tripod"),
                  during=during)
    assert marks["logged_in_handler"] == 0
    shutdown = [t for t, _, m in run.log if m.startswith("SIGINT received")]
    assert len(shutdown) == 1 and shutdown[0] > marks["t"]  # logged by the tick after
    assert run.summary.final_mode == "unloaded" and run.summary.faults == []
