"""The service on a loaded host (issue 11 item 3): a device the host starves is reported as
"host too busy"; a real fault — the device process stopped or killed, or a fault injected
into it — still trips the e-stop within the configured silence, with two CPU hogs running."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from simrun import SimRun, run_sim, shipped

from firmware_host.description.model import FaultPolicy
from firmware_host.runner import run_service
from firmware_host.service import Service, walk_when_standing
from firmware_host.service_io import ServiceLinks
from firmware_host.simulation import SimulatedRobot

RATE_HZ = 250.0  # the shipped quadruped's loop
BOUND = 25  # ticks of silence before a joint is lost: 0.1 s at 250 Hz
SILENT_S = BOUND / RATE_HZ


def _hogs(count: int, cpus: set[int] | None = None) -> list[subprocess.Popen[bytes]]:
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    for hog in hogs:
        if cpus is not None:
            os.sched_setaffinity(hog.pid, cpus)
    return hogs


def _spinning(hogs: list[subprocess.Popen[bytes]]) -> list[subprocess.Popen[bytes]]:
    """``hogs``, once each has spun 50 ms of CPU time (past Python's start-up)."""
    deadline = time.monotonic() + 10
    for hog in hogs:
        while _cpu_seconds(hog.pid) < 0.05:
            assert time.monotonic() < deadline, "a CPU hog never started spinning"
            time.sleep(0.01)
    return hogs


def _cpu_seconds(pid: int) -> float:
    """User and system time of process ``pid`` so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _stop(hogs: list[subprocess.Popen[bytes]]) -> None:
    for hog in hogs:
        hog.kill()
        hog.wait()


@pytest.fixture
def two_hogs() -> Iterator[None]:
    hogs = _hogs(2)
    try:
        yield
    finally:
        _stop(hogs)


def _fault_mid_walk(
    act: Callable[[SimulatedRobot], object], undo: Callable[[SimulatedRobot], object] | None = None
) -> tuple[SimRun, dict[str, Any]]:
    """Walk the quadruped; 1 s in, ``act`` on its simulated robot; note when the e-stop
    came; ``undo`` 0.5 s after it."""
    marks: dict[str, Any] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and service.t > 1.0 and "acted" not in marks:
            act(robot)
            marks["acted"] = service.tick
        if service.mode.value == "estop" and "estop" not in marks:
            marks["estop"] = service.tick
        if "estop" in marks and "undone" not in marks and service.tick > marks["estop"] + 125:
            if undo is not None:
                undo(robot)
            marks["undone"] = service.tick

    description = shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=SILENT_S))
    run = run_sim(description, duration=3.5, script=walk_when_standing("walk"), during=during)
    return run, marks


def _world(robot: SimulatedRobot) -> int:
    (pid,) = robot.device_pids
    return pid


def _threads(pid: int) -> list[int]:
    return [int(task.name) for task in Path(f"/proc/{pid}/task").iterdir()]


@pytest.mark.slow
@pytest.mark.exclusive
def test_a_device_the_host_starves_is_reported_as_host_too_busy() -> None:
    # The hog spins on CPU 0 before the walk (not started in the tick, which would wait
    # for its fork and leave the world running through Python's start-up).
    hogs = _spinning(_hogs(1, {0}))

    def starve(robot: SimulatedRobot) -> None:
        # The world's threads run only when CPU 0 has nothing else to do, and it has a hog.
        for tid in _threads(_world(robot)):
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
            os.sched_setaffinity(tid, {0})

    def feed(robot: SimulatedRobot) -> None:
        _stop(hogs)
        for tid in _threads(_world(robot)):
            os.sched_setaffinity(tid, set(range(os.cpu_count() or 1)))

    try:
        run, marks = _fault_mid_walk(starve, feed)
    finally:
        _stop(hogs)
    assert "acted" in marks and "estop" in marks, (run.summary.faults, run.modes)
    fault = run.summary.faults[0]
    found = re.match(r"[A-Z]{2}_\w+: no reply for ([\d.]+) s; host too busy \(", fault)
    assert found, fault
    assert "a device thread waited" in fault
    # The rule fired at the first tick after the silence passed its bound...
    assert SILENT_S <= float(found[1]) <= SILENT_S + 2 / RATE_HZ, fault
    # ...but the silence began only once the starvation had taken hold. A SCHED_IDLE
    # thread still gets slivers of CPU 0 beside the hog (CFS weight 3 against 1024), and
    # the world answered for 6-11 ticks more in 3 of 8 runs (32-37 ticks act to e-stop,
    # for 26 of silence). So this is bounded loosely; the exact bounds from the act are
    # the stopped and the killed device's below, whose silence starts at the act.
    assert marks["estop"] - marks["acted"] <= 2 * BOUND, fault


@pytest.mark.slow
@pytest.mark.exclusive
@pytest.mark.usefixtures("two_hogs")
def test_a_stopped_device_process_trips_in_time_on_a_loaded_host_and_is_blamed() -> None:
    run, marks = _fault_mid_walk(
        lambda robot: os.kill(_world(robot), signal.SIGSTOP),
        lambda robot: os.kill(_world(robot), signal.SIGCONT),
    )
    assert "acted" in marks and "estop" in marks, (run.summary.faults, run.modes)
    assert marks["estop"] - marks["acted"] <= BOUND + 3
    # The e-stop's fault; after SIGCONT every joint answers again, so the walk-down at the
    # end crouches from the e-stop, and a starved resumed device may fault once more there.
    fault = run.summary.faults[0]
    assert re.match(r"[A-Z]{2}_\w+: no reply for ", fault), fault
    assert "host too busy" not in fault


@pytest.mark.slow
@pytest.mark.exclusive
@pytest.mark.usefixtures("two_hogs")
def test_an_injected_silence_trips_in_time_on_a_loaded_host() -> None:
    run, marks = _fault_mid_walk(
        lambda robot: robot.request("inject", bus="leg2", fault="silent", can_id=3, silent=True)
    )
    assert "acted" in marks and "estop" in marks, (run.summary.faults, run.modes)
    assert marks["estop"] - marks["acted"] <= BOUND + 3
    (fault,) = run.summary.faults
    assert re.fullmatch(r"RL_knee: no reply for [\d.]+ s", fault), fault


@pytest.mark.slow
@pytest.mark.exclusive
@pytest.mark.usefixtures("two_hogs")
def test_a_killed_device_process_trips_in_time_on_a_loaded_host() -> None:
    marks: dict[str, int] = {}
    description = shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=SILENT_S))
    with SimulatedRobot(description) as robot:
        walk = walk_when_standing("walk")

        def script(service: Service) -> None:
            walk(service)
            if service.mode.value == "walk" and service.t > 1.0 and "acted" not in marks:
                os.kill(_world(robot), signal.SIGKILL)
                marks["acted"] = service.tick
            if service.mode.value == "estop" and "estop" not in marks:
                marks["estop"] = service.tick

        summary = run_service(
            robot.description, ServiceLinks(echo_log=False), duration=2.5, script=script,
            device_pids=robot.device_pids,
        )
    assert "acted" in marks and "estop" in marks, summary.faults
    assert marks["estop"] - marks["acted"] <= BOUND + 3
    (fault,) = summary.faults
    assert re.match(r"[A-Z]{2}_\w+: ", fault) and "host too busy" not in fault, fault
    assert summary.final_mode == "estop"


ACTS = {
    "injected silence": lambda robot: robot.request(
        "inject", bus="leg2", fault="silent", can_id=3, silent=True
    ),
    "stopped device process": lambda robot: os.kill(_world(robot), signal.SIGSTOP),
}


@pytest.mark.slow
@pytest.mark.parametrize("act", ACTS)
def test_a_bus_that_answers_the_others_is_told_from_a_device_side_that_stopped(act: str) -> None:
    """The rule that keeps "host too busy" off a joint whose own device went quiet: its bus
    answered the other joints after its request; a stopped device side answers nobody."""
    seen: dict[str, bool] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and service.t > 1.0 and "acted" not in seen:
            ACTS[act](robot)
            seen["acted"] = True
        if service.mode.value == "estop" and "lost" not in seen:
            seen["lost"] = True
            seen.update(
                (f.joint, service.hardware.bus_kept_answering_others(f.joint))
                for f in service.hardware.lost_joints()
            )
            if act == "stopped device process":
                os.kill(_world(robot), signal.SIGCONT)

    description = shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=SILENT_S))
    run_sim(description, duration=2.5, script=walk_when_standing("walk"), during=during)
    lost = {joint: answered for joint, answered in seen.items() if joint not in ("acted", "lost")}
    if act == "injected silence":
        assert lost == {"RL_knee": True}
    else:
        assert lost and not any(lost.values()), lost
