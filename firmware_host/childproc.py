"""Child processes of the service that the terminal's signals do not reach (issue 11).

Ctrl-C makes the terminal send SIGINT to its whole foreground process group. The service
answers it by walking the robot down, which takes seconds; its children (the simulated
robot, the recorder) must go on serving and recording meanwhile and stop when the service
stops them, not when the terminal says so.

:func:`start_detached` spawns a child in a process group of its own, so no signal the
terminal sends (SIGINT, SIGQUIT, SIGTSTP) reaches it, and with SIGINT ignored, so neither
does a ``kill -INT`` aimed at the service's group. The child can only leave the group once
its interpreter runs, so the starting thread blocks SIGINT across the spawn: a Ctrl-C in
that window stays pending in the child (it inherits the mask) and is discarded when the
child ignores SIGINT, before it unblocks it.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable
from multiprocessing.process import BaseProcess
from typing import Any

from firmware_host.realtime import raise_priority


def start_detached(
    target: Callable[..., object],
    args: tuple[Any, ...],
    *,
    name: str,
    priority: int | None = None,
) -> BaseProcess:
    """Start ``target(*args)`` in a spawned, daemonic child out of the terminal's reach
    (module docstring); with ``priority``, the child first raises itself to SCHED_FIFO at
    that priority where permitted (:func:`~firmware_host.realtime.raise_priority`).
    ``target`` and ``args`` must pickle (a module-level function, plain data, pipes)."""
    context = multiprocessing.get_context("spawn")
    process = context.Process(
        target=_detached_main, args=(target, args, priority), name=name, daemon=True
    )
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        process.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    return process


def _detached_main(target: Callable[..., object], args: tuple[Any, ...],
                   priority: int | None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # discards a SIGINT pending since the spawn
    os.setpgid(0, 0)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if priority is not None:
        raise_priority(priority)
    target(*args)
