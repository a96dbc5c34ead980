"""Fixtures for the LX-224HV tests: simulated buses and raw ports that are always closed."""

from __future__ import annotations

from collections.abc import Callable, Iterator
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
