"""Waiting out a tick while serving several LX buses from one thread (docs/design.md §2).

Each read round trip needs the driver to run once its reply is in (or overdue); this wait
blocks only in select() on the buses' descriptors, with a timeout at the earliest
``wake_at``, and calls ``collect`` on the buses that need it.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable, Sequence
from typing import Protocol


class Servable(Protocol):
    """What :func:`serve_until` needs of a bus (``LX224Bus`` has it)."""

    @property
    def wake_at(self) -> float: ...

    def fileno(self) -> int: ...

    def collect(self, now: float) -> None: ...


def wait_readable(buses: Sequence[Servable], timeout: float) -> list[Servable]:
    """Block up to ``timeout`` [s] until one of ``buses`` has bytes; the ready ones."""
    fds: dict[int, Servable] = {}
    for bus in buses:
        try:
            fds[bus.fileno()] = bus
        except OSError:  # a URL transport without a descriptor: poll
            timeout = min(timeout, 0.0005)
    if not fds:
        time.sleep(timeout)
        return list(buses)
    ready, _, _ = select.select(list(fds), [], [], timeout)
    return [fds[fd] for fd in ready]


def serve_until(
    buses: Sequence[Servable], deadline: float, clock: Callable[[], float] = time.monotonic
) -> None:
    """Serve ``buses`` until ``clock()`` reaches ``deadline`` [s]: the tick's wait.

    Calls each bus's ``collect`` when its port is readable or its ``wake_at`` has passed,
    so every bus gets its full read rate from one thread."""
    while True:
        now = clock()
        if now >= deadline:
            return
        wake = min([deadline, *(b.wake_at for b in buses)])
        ready = wait_readable(buses, max(0.0, wake - now))
        now = clock()
        for bus in buses:
            if bus in ready or bus.wake_at <= now:
                bus.collect(now)
