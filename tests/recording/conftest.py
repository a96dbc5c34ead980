"""Fixtures for the recording tests: one real recording per robot, shared read-only."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing import resource_tracker
from pathlib import Path
from typing import Any

import pytest
from recording_driver import GAITS, ROBOTS, SOFTWARE, SyntheticLoop, robot_layout

from firmware_host.recording.recorder import Recorder, RecordingSummary
from firmware_host.recording.records import RecordLayout

RATE_HZ = 500.0
TICKS = 600


@pytest.fixture(scope="session", autouse=True)
def _resource_tracker() -> None:
    """The ``spawn`` start method runs one resource-tracker process per interpreter for
    the rest of its life; start it before the first test so that the leak check of
    ``tests/conftest.py`` counts it as already there."""
    resource_tracker.ensure_running()


@dataclass(frozen=True)
class Recorded:
    robot: str
    layout: RecordLayout
    toml: str
    loop: SyntheticLoop
    path: Path
    summary: RecordingSummary


@pytest.fixture(scope="session")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Recorded]:
    """600 ticks at 500 Hz of each shipped robot, recorded to a real file and closed."""
    out = {}
    for robot in ROBOTS:
        layout, toml = robot_layout(robot)
        path = tmp_path_factory.mktemp("rec") / f"{robot}.mcap"
        rec = Recorder.start(path, layout, toml, SOFTWARE)
        loop = SyntheticLoop(layout, GAITS[robot], RATE_HZ)
        try:
            loop.run(rec, TICKS)
        finally:
            summary = rec.close()
        out[robot] = Recorded(robot, layout, toml, loop, path, summary)
    return out


@pytest.fixture
def hexapod() -> tuple[RecordLayout, str]:
    return robot_layout("hexapod")


@pytest.fixture
def start_recorder(hexapod: tuple[RecordLayout, str]) -> Iterator[Callable[..., Recorder]]:
    """``start_recorder(target, **options)``: a hexapod Recorder, closed after the test."""
    started: list[Recorder] = []

    def start(target: Path, **options: Any) -> Recorder:
        layout, toml = hexapod
        rec = Recorder.start(target, layout, toml, SOFTWARE, **options)
        started.append(rec)
        return rec

    yield start
    for rec in started:
        rec.close(timeout=5.0)
