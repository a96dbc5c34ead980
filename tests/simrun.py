"""Run the real service in-process against a simulated robot, and read back what it did."""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import FaultPolicy, RobotDescription
from firmware_host.runner import run_service
from firmware_host.service import RunSummary, Service
from firmware_host.service_io import ServiceLinks
from firmware_host.simulation import SimulatedRobot


@dataclass
class SimRun:
    description: RobotDescription
    summary: RunSummary
    times: np.ndarray  # (samples,) monotonic s
    joints: np.ndarray  # (samples, n_joints) rad, as the devices held them
    bodies: list[Any]  # BodyState per sample
    limp_at_end: list[bool]
    log: list[tuple[float, str, str]]
    modes: list[tuple[float, str]]  # (monotonic s, mode) at every tick where it changed
    during: dict[str, Any]


# How long a joint may stay silent in the tolerant descriptions: a simulator starved of
# CPU on a loaded machine rides it out (fault policies are tested on their own).
TOLERANT_SILENCE_S = 20.0
# The stand-up and rest ramps of the test descriptions: the shipped 2 s each were 4 s of
# every end-to-end run (ramps are tested on their own).
TEST_STANDUP_S = 0.5


def shipped(robot: str, **changes: Any) -> RobotDescription:
    """A shipped description with :data:`TEST_STANDUP_S` ramps; unless ``faults`` is
    given, one that tolerates a simulator starved of CPU for seconds (fault policies are
    tested on their own)."""
    changes.setdefault("faults", FaultPolicy(silent_seconds_to_estop=TOLERANT_SILENCE_S))
    changes.setdefault("standup_seconds", TEST_STANDUP_S)
    return replace(load_description(shipped_description_path(robot)), **changes)


def tolerant_copy(robot: str, directory: Path, extra: str = "") -> Path:
    """A copy of a shipped description file with :func:`shipped`'s ramps and fault
    policy, which rides out a CPU-starved simulator (for tests that run the ``gaitd``
    command); ``extra`` TOML is appended."""
    text = shipped_description_path(robot).read_text()
    wanted = {"silent_seconds_to_estop": TOLERANT_SILENCE_S, "standup_seconds": TEST_STANDUP_S}
    lines = text.splitlines()
    for key, value in wanted.items():
        at = [i for i, line in enumerate(lines) if line.startswith(f"{key} =")]
        assert len(at) == 1, f"{robot}.toml has no single {key} line"
        lines[at[0]] = f"{key} = {value}"
    path = directory / f"{robot}.toml"
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


def pointed_at_sim(text: str, endpoints: dict[str, dict[str, str]]) -> str:
    """A shipped hexapod description's text with each bus's and the IMU's port replaced by
    a :class:`SimulatedRobot`'s ``endpoints``: ``gaitd run`` then drives the simulation."""
    for bus in ("bus0", "bus1", "bus2"):
        text = text.replace(f'port = "/dev/gaitd-{bus}"', f'port = "{endpoints[bus]["port"]}"')
    text = text.replace('port = "/dev/gaitd-imu"', f'port = "{endpoints["imu"]["port"]}"')
    return re.sub(r'echo = "auto"', 'echo = "off"', text)


def run_sim(
    description: RobotDescription,
    duration: float,
    script: Callable[[Service], None] | None = None,
    during: Callable[[SimulatedRobot, Service], Any] | None = None,
    terrain: str = "flat",
) -> SimRun:
    """Run ``duration`` s (then the walk-down); ``during(robot, service)`` is called every
    tick after ``script`` and may inject faults; its last return values are kept by key."""
    links = ServiceLinks(echo_log=False)
    modes: list[tuple[float, str]] = []
    kept: dict[str, Any] = {}
    with SimulatedRobot(description, terrain=terrain) as robot:

        def each_tick(service: Service) -> None:
            if not modes or modes[-1][1] != service.mode.value:
                modes.append((time.monotonic(), service.mode.value))
            if script is not None:
                script(service)
            if during is not None:
                result = during(robot, service)
                if isinstance(result, dict):
                    kept.update(result)

        summary = run_service(
            robot.description, links, duration=duration, script=each_tick,
            device_pids=robot.device_pids,
        )
        history = robot.request("history")
        limp = robot.request("limp")
    times = np.array([h[0] for h in history])
    joints = np.array([h[1] for h in history])
    return SimRun(
        description,
        summary,
        times,
        joints,
        [h[2] for h in history],
        limp,
        links.log_lines,
        modes,
        kept,
    )
