"""``gaitd sim`` records the simulated body's true pose and sums up how far it walked.

A real ``gaitd sim --record`` run, its MCAP read back: ``/tf`` world → base_link moves
forward by about the distance the summary line prints. ``fell`` both ways: the walk does
not fall; the physics quadruped pushed hard sideways does (trunk past 60° of tilt or below
45 % of its stand height, ``sim_stub.twin.model.fallen``), and its ``/tf`` shows it.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader
from simrun import shipped, tolerant_copy

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import FaultPolicy
from firmware_host.modes import Mode
from firmware_host.runner import Travel, open_links, print_summary, run_service
from firmware_host.service import RunSummary, Service, walk_when_standing
from firmware_host.simulation import SimulatedRobot

SUMMARY = re.compile(r"distance (\d+\.\d\d) m  fell (yes|no)(  world stalled .*)?$")


def _tf(path: Path) -> list[dict[str, dict[str, float]]]:
    with path.open("rb") as stream:
        frames = [json.loads(m.data) for _s, _c, m in make_reader(stream).iter_messages(
            topics=["/tf"])]
    return [f for f in frames if f["child_frame_id"] == "base_link"]  # not the joints


def _tilt(q: dict[str, float]) -> float:
    """Angle [rad] between the trunk's z axis and the world's, from a unit quaternion."""
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q["x"] ** 2 + q["y"] ** 2))))


@pytest.mark.slow
def test_gaitd_sim_records_where_the_body_walked(tmp_path: Path) -> None:
    record = tmp_path / "walk.mcap"
    done = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "sim", "--config",
         str(tolerant_copy("hexapod", tmp_path)), "--duration", "5.5", "--no-network",
         "--record", str(record)],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip().splitlines()[-1]
    found = SUMMARY.search(line)
    assert found, line
    distance, fell = float(found[1]), found[2]
    assert fell == "no"
    assert distance > 0.15  # tripod, ~5 s of walking: about 0.1 m/s on the kinematic body
    tf = _tf(record)
    start, end = tf[0]["translation"], tf[-1]["translation"]
    moved = math.hypot(end["x"] - start["x"], end["y"] - start["y"])
    assert moved == pytest.approx(distance, abs=0.01)
    assert end["x"] - start["x"] > 0.9 * distance  # forward, the way it faced
    assert start["z"] > 0.0  # the trunk's true height, not the zero of an attitude-only /tf


def _push_when_walking(robot: SimulatedRobot, after: float, velocity: float
                       ) -> tuple[list[float], Callable[[Service], None]]:
    """A :meth:`Service.run` script: walk, and once walking for ``after`` [s] push the
    trunk sideways by ``velocity`` [m/s] (once); remembers when."""
    walk = walk_when_standing()
    pushed: list[float] = []

    def script(service: Service) -> None:
        walk(service)
        if service.mode is Mode.WALK and not pushed:
            walking = [t for t, _, m in service.links.log_lines if m.endswith("-> walk")]
            if walking and service.t - walking[0] >= after:
                robot.request("push", velocity=(0.0, velocity, 0.0))
                pushed.append(service.t)

    return pushed, script


@pytest.mark.slow
def test_a_hard_push_topples_the_physics_quadruped_and_the_summary_says_so(
        tmp_path: Path) -> None:
    description = shipped("quadruped", faults=FaultPolicy(silent_seconds_to_estop=4.0))
    record = tmp_path / "fall.mcap"
    links = open_links(description, network=False, record=str(record), echo_log=False)
    try:
        with SimulatedRobot(description, plant="mujoco") as robot:
            pushed, script = _push_when_walking(robot, after=1.0, velocity=2.5)
            summary = run_service(robot.description, links, duration=4.5,
                                  script=script, pose_source=robot.ground_truth)
            travel = Travel(robot.ground_truth.distance, robot.ground_truth.fell)
    finally:
        links.close()
    assert pushed, "the robot never walked for a second"
    line = io.StringIO()
    print_summary(summary, line, travel=travel)
    assert line.getvalue().rstrip().endswith("fell yes"), line.getvalue()
    tf = _tf(record)
    tilt = max(_tilt(m["rotation"]) for m in tf)
    sideways = max(abs(m["translation"]["y"]) for m in tf)
    assert tilt > math.radians(60.0), (tilt, line.getvalue(), summary.faults)
    assert sideways > 0.3, (sideways, line.getvalue(), summary.faults)  # it went sideways


def test_a_world_the_host_stops_reports_the_stall_and_the_summary_names_it() -> None:
    description = load_description(shipped_description_path("hexapod"))
    with SimulatedRobot(description) as robot:
        (pid,) = robot.device_pids
        time.sleep(0.2)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.3)
        os.kill(pid, signal.SIGCONT)
        time.sleep(0.1)
        stalls = [length for _, length in robot.request("stalls")]
    assert any(0.28 <= length < 2.0 for length in stalls), stalls
    line = io.StringIO()
    print_summary(RunSummary(final_mode="unloaded"), line, travel=Travel(1.5, True, (0.31, 0.05)))
    assert line.getvalue().rstrip().endswith(
        "distance 1.50 m  fell yes  world stalled 2× (longest 0.31 s: the host starved the "
        "simulation)"), line.getvalue()
    line = io.StringIO()
    print_summary(RunSummary(final_mode="unloaded"), line, travel=Travel(1.5, False))
    assert line.getvalue().rstrip().endswith("distance 1.50 m  fell no"), line.getvalue()


def test_a_push_on_the_kinematic_body_is_refused() -> None:
    description = load_description(shipped_description_path("hexapod"))
    with SimulatedRobot(description) as robot, pytest.raises(Exception, match="physics body"):
        robot.request("push", velocity=(0.0, 1.0, 0.0))


@pytest.mark.slow
def test_the_physics_hexapod_lowered_to_rest_has_not_fallen(tmp_path: Path) -> None:
    """The walk-down's rest pose puts the hexapod's belly on the ground, below the fall
    height: a deliberate crouch, which the summary must not call a fall."""
    record = tmp_path / "rest.mcap"
    done = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "sim", "--physics", "--config",
         str(tolerant_copy("hexapod", tmp_path)), "--duration", "3", "--no-network",
         "--record", str(record)],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip().splitlines()[-1]
    found = SUMMARY.search(line)
    assert found and found[2] == "no", line
    heights = [m["translation"]["z"] for m in _tf(record)]
    assert heights[-1] < 0.45 * max(heights)  # it did lie down, below the fall height
