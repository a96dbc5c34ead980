"""Real-time set-up of the control thread (issue 5 "Loop"; docs/ref/runtime.md §3.2, §4.1–4.2).

:func:`apply_realtime` is called by the control thread itself, after the Zenoh session is
open (threads inherit the scheduling policy, so raising it earlier would make Zenoh's
runtime threads SCHED_FIFO too). What it changes and for whom:

=====================  ===================  =========================================
step                   scope                needs
=====================  ===================  =========================================
SCHED_FIFO priority    calling thread only  ``LimitRTPRIO=`` ≥ priority or CAP_SYS_NICE
timer slack 1 ns       calling thread only  nothing
``mlockall``           whole process        ``LimitMEMLOCK=infinity`` or CAP_IPC_LOCK
``gc.freeze``          whole process        nothing
=====================  ===================  =========================================

:func:`raise_priority` is for processes that stand in for hardware (``gaitd sim``'s simulated
devices, issue 11): called first thing in such a process, it gives the calling thread, and so
every thread it starts later, SCHED_FIFO or failing that a negative nice value, so that
they keep time on a loaded machine as the hardware they simulate would.
:func:`priority_of` says what a thread got.

Without the privileges it does what it can and returns a :class:`RealtimeReport` whose
``warning`` is one sentence naming what was not applied and the unit setting that grants
it; it never raises for a missing privilege. Memory is only locked when the locked-memory
limit is unlimited (or the process holds CAP_IPC_LOCK): with ``MCL_FUTURE`` and a finite
limit, every later allocation that crosses the limit would fail with ``MemoryError``.

The garbage collector is collected and frozen (every object alive now moves to the
permanent generation, so collections only scan what the loop allocates later) but stays
enabled, so a long-running service cannot leak reference cycles without bound.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import os
import resource
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

_MCL_CURRENT = 1
_MCL_FUTURE = 2
_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_CAP_IPC_LOCK = 14
_CAP_SYS_NICE = 23
# The nice value a device process asks for when SCHED_FIFO is refused (-20 is the highest).
DEVICE_NICE = -10

_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


@dataclass(frozen=True, slots=True)
class RealtimeReport:
    """What :func:`apply_realtime` achieved.

    Attributes:
        priority: SCHED_FIFO priority now in force on the calling thread, or None.
        memory_locked: the process's memory is locked (current and future pages).
        gc_frozen: the objects alive at set-up were moved to the permanent generation.
        timer_slack_ns: the calling thread's timer slack afterwards, ns.
        warning: one sentence naming what was requested but not applied, or None.
    """

    priority: int | None
    memory_locked: bool
    gc_frozen: bool
    timer_slack_ns: int
    warning: str | None


def apply_realtime(priority: int | None, lock_memory: bool, freeze_gc: bool) -> RealtimeReport:
    """Make the calling thread as real-time as the process is permitted to.

    Args:
        priority: SCHED_FIFO priority (1–99 on Linux) for the calling thread, or None to
            leave its scheduling policy alone.
        lock_memory: lock all current and future pages of the process (``mlockall``).
        freeze_gc: collect, then freeze the garbage collector's current objects.

    Raises:
        ValueError: ``priority`` outside the range SCHED_FIFO accepts (nothing is changed).
    """
    if priority is not None:
        low = os.sched_get_priority_min(os.SCHED_FIFO)
        high = os.sched_get_priority_max(os.SCHED_FIFO)
        is_int = isinstance(priority, int) and not isinstance(priority, bool)
        if not is_int or not low <= priority <= high:
            raise ValueError(
                f"real-time priority must be an integer {low}..{high} (SCHED_FIFO), "
                f"got {priority!r}"
            )
    problems: list[str] = []
    applied_priority: int | None = None
    if priority is not None:
        try:
            # Reset on fork: whatever this thread starts later (the recorder, a simulator,
            # any child of a process that ran the service in-process) must not inherit
            # SCHED_FIFO, where a busy child would starve every normal process.
            os.sched_setscheduler(
                0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority)
            )
            applied_priority = priority
        except PermissionError:
            problems.append(
                f"SCHED_FIFO priority {priority} not permitted (RLIMIT_RTPRIO is "
                f"{_limit_text(resource.RLIMIT_RTPRIO)}; set LimitRTPRIO={priority} or higher)"
            )
    slack_ns = _set_timer_slack()
    memory_locked = False
    if lock_memory:
        problem = _lock_memory()
        if problem is None:
            memory_locked = True
        else:
            problems.append(problem)
    if freeze_gc:
        gc.collect()
        gc.freeze()
    warning = None
    if problems:
        warning = "real-time set-up incomplete, running on: " + "; ".join(problems)
    return RealtimeReport(applied_priority, memory_locked, freeze_gc, slack_ns, warning)


def raise_priority(priority: int) -> None:
    """Give the calling thread, and the threads it starts afterwards, SCHED_FIFO at
    ``priority`` (1–99) or, if that is refused, the highest priority within
    :data:`DEVICE_NICE` that the nice limit permits; without either, leave it alone.
    Never raises for a missing privilege; :func:`priority_of` tells what was granted.

    Raises:
        ValueError: ``priority`` outside the range SCHED_FIFO accepts (nothing is changed).
    """
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= priority <= high:
        raise ValueError(f"real-time priority must be {low}..{high} (SCHED_FIFO), got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return
    except PermissionError:
        pass
    nice = DEVICE_NICE
    if not _has_capability(_CAP_SYS_NICE):
        soft, _hard = resource.getrlimit(resource.RLIMIT_NICE)  # permits nice >= 20 - soft
        lowest = 20 - (40 if soft == resource.RLIM_INFINITY else soft)
        nice = max(nice, lowest)
    if nice < os.getpriority(os.PRIO_PROCESS, 0):
        with contextlib.suppress(PermissionError):
            os.setpriority(os.PRIO_PROCESS, 0, nice)  # on Linux: this thread only


@contextlib.contextmanager
def scheduling_restored() -> Iterator[None]:
    """Give the calling thread back its scheduling policy and priority on exit: a process
    that ran the service in-process (a test, a notebook) is not left SCHED_FIFO."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


def priority_of(tid: int) -> str:
    """The scheduling of thread (or process) ``tid`` in words: ``SCHED_FIFO 79``,
    ``nice -10`` or ``normal``."""
    if os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(tid).sched_priority}"
    nice = os.getpriority(os.PRIO_PROCESS, tid)
    return f"nice {nice}" if nice < 0 else "normal"


def _set_timer_slack() -> int:
    # 1 ns instead of the default 50 µs: helps when SCHED_FIFO was refused (the kernel
    # applies no slack to real-time threads anyway). Always permitted for oneself.
    _libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(1), 0, 0, 0)
    return int(_libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0))


def _lock_memory() -> str | None:
    soft, _hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft != resource.RLIM_INFINITY and not _has_capability(_CAP_IPC_LOCK):
        return (
            f"memory not locked (RLIMIT_MEMLOCK is {_limit_text(resource.RLIMIT_MEMLOCK)} bytes; "
            "locking under a finite limit would make later allocations fail; "
            "set LimitMEMLOCK=infinity)"
        )
    if _libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        return f"memory not locked (mlockall: {os.strerror(err)})"
    return None


def _has_capability(bit: int) -> bool:
    for line in Path("/proc/thread-self/status").read_text().splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> bit & 1)
    return False


def _limit_text(which: int) -> str:
    soft, _hard = resource.getrlimit(which)
    return "unlimited" if soft == resource.RLIM_INFINITY else str(soft)
