"""Fixtures for the LX-224HV tests: simulated buses (in this process or in a ``gaitd servo
sim`` process) and raw ports, always closed."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import serial

from sim_stub.lx224_bus import SimServoBus


@pytest.fixture
def make_sim() -> Iterator[Callable[..., SimServoBus]]:
    """Start simulated buses (``SimServoBus`` arguments); all are closed after the test."""
    sims: list[SimServoBus] = []

    def make(*args: Any, **kwargs: Any) -> SimServoBus:
        sim = SimServoBus(*args, **kwargs)
        sims.append(sim)
        sim.start()
        return sim

    yield make
    for sim in sims:
        sim.close()


@pytest.fixture
def raw_port() -> Iterator[Callable[[str], serial.Serial]]:
    """Open a plain pyserial port on a simulator (the simulator's side of the contract)."""
    ports: list[serial.Serial] = []

    def open_port(path: str) -> serial.Serial:
        port = serial.serial_for_url(path, baudrate=115200, timeout=0.1)
        ports.append(port)
        return port

    yield open_port
    for port in ports:
        port.close()


SimProcess = tuple[subprocess.Popen[str], list[Any]]


def as_device(pid: int) -> None:
    """Give every thread of process ``pid`` SCHED_FIFO priority 1 where this user may: a
    servo is never descheduled, and a simulator that a loaded machine runs 50 ms late
    would look like (and cause the symptoms of) a late servo. Its threads sleep in select()
    between bytes, so they take little from the rest of the machine."""
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(PermissionError, ProcessLookupError, OSError):
            os.sched_setscheduler(int(task.name), os.SCHED_FIFO, os.sched_param(1))


@pytest.fixture
def sim_process() -> Iterator[Callable[..., SimProcess]]:
    """Start ``gaitd servo sim`` processes (the device side outside the test's process and
    its GIL, at real-time priority where allowed: :func:`as_device`): (process, its buses);
    each is killed if still running, and reaped."""
    procs: list[subprocess.Popen[str]] = []

    def start(*argv: str) -> SimProcess:
        proc = subprocess.Popen(
            [sys.executable, "-m", "firmware_host.cli", "servo", "sim", "--json", *argv],
            stdout=subprocess.PIPE,
            text=True,
        )
        procs.append(proc)
        assert proc.stdout is not None
        buses = json.loads(proc.stdout.readline())["buses"]  # printed once serving
        as_device(proc.pid)
        return proc, buses

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
