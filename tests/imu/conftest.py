"""Fixtures for the IMU tests: a bare pty pair and a patient wait for loaded machines."""

from __future__ import annotations

import os
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest

# The machine running the suite is shared and loaded: waits are generous, never tight.
WAIT_S = 5.0


@dataclass
class PtyPair:
    """The test plays the device on ``master``; the driver opens ``path``."""

    master: int
    slave: int
    path: str

    def send(self, data: bytes) -> None:
        os.write(self.master, data)


@pytest.fixture
def pty_pair() -> Iterator[PtyPair]:
    master, slave = os.openpty()
    tty.setraw(slave)
    pair = PtyPair(master, slave, os.ttyname(slave))
    yield pair
    for fd in (pair.master, pair.slave):
        if fd >= 0:
            os.close(fd)


Until = Callable[[Callable[[], bool]], bool]


@pytest.fixture
def until() -> Until:
    """``until(condition)``: poll ``condition`` every 2 ms for up to WAIT_S; its last value."""

    def wait(condition: Callable[[], bool]) -> bool:
        deadline = time.monotonic() + WAIT_S
        while not condition():
            if time.monotonic() > deadline:
                return condition()
            time.sleep(0.002)
        return True

    return wait
