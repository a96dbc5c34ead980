"""Whether a silent device is the host's fault (issue 11 item 3): the decision with numbers,
the numbers from real processes."""

from __future__ import annotations

import ctypes
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_host import hostload
from firmware_host.hostload import HostEvidence, HostLoad, describe, host_too_busy

WINDOW = 0.1
# The real-time tests run hogs at SCHED_FIFO 1 and pty round trips at 2.
NEEDS_REAL_TIME = pytest.mark.skipif(
    os.sched_get_priority_max(os.SCHED_FIFO) < 2 or os.geteuid() != 0,
    reason="needs SCHED_FIFO (root)",
)


@pytest.mark.parametrize(
    ("lateness", "device_wait", "pressure", "transfer", "busy"),
    [
        (0.0, None, None, None, False),  # nothing known: blame the device
        (0.05, None, None, None, True),  # the loop woke half the window late
        (0.049, None, None, None, False),
        (0.06, 0.0, 0.0, None, True),  # a late loop excuses the device whatever else is known
        (0.001, 0.6, 1.0, None, True),  # the device process waited for a CPU most of the window
        (0.001, 0.5, 0.0, None, True),
        (0.001, 0.1, 1.0, None, False),  # saturated host, but the device was not waiting: its fault
        (0.001, 0.0, 1.0, None, False),  # a stopped or killed device process waits for nothing
        (0.001, None, 0.5, None, True),  # devices unmeasured: host-wide pressure decides
        (0.001, None, 0.49, None, False),
        (0.001, None, None, None, False),  # no PSI on this kernel
        # The kernel worker that carries tty bytes waited: the devices' own threads did not
        (0.001, 0.0, 1.0, 0.5, True),
        (0.001, 0.0, 1.0, 0.49, False),
        (0.001, None, 0.0, 0.9, True),
    ],
)
def test_host_too_busy(
    lateness: float,
    device_wait: float | None,
    pressure: float | None,
    transfer: float | None,
    busy: bool,
) -> None:
    evidence = HostEvidence(WINDOW, lateness, device_wait, pressure, transfer)
    assert host_too_busy(evidence) is busy


@pytest.mark.parametrize("window", [0.0, -0.1, float("nan")])
def test_a_window_that_is_not_positive_is_refused(window: float) -> None:
    with pytest.raises(ValueError, match="window_s must be positive"):
        host_too_busy(HostEvidence(window, 0.0))
    with pytest.raises(ValueError, match="window_s must be positive"):
        HostLoad(window)


def test_describe_names_every_number_it_has() -> None:
    text = describe(HostEvidence(WINDOW, 0.0021, 0.81, 0.97, 0.6))
    assert text == (
        "loop up to 2.1 ms late, a device thread waited 81% of the time for a CPU, "
        "a kernel worker carrying tty bytes waited 60% of the time, CPU pressure 97%"
    )
    assert describe(HostEvidence(WINDOW, 0.0)) == "loop up to 0.0 ms late"


def test_lateness_counts_only_within_the_window() -> None:
    load = HostLoad(WINDOW)
    load.sample(10.00, 0.080)  # long before
    for k in range(1, 60):
        load.sample(10.0 + k * 0.004, 0.001 if k != 50 else 0.030)
    now = 10.0 + 59 * 0.004
    evidence = load.evidence(now)
    load.close()
    assert evidence.loop_lateness_s == pytest.approx(0.030)
    assert evidence.device_wait is None


def _busy_child() -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


@pytest.fixture
def cpu0_hogs() -> Iterator[None]:
    """Three busy processes pinned to CPU 0, for a second or so: the host's load."""
    hogs = [_busy_child() for _ in range(3)]
    for hog in hogs:
        os.sched_setaffinity(hog.pid, {0})
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def _device_wait(pid: int, seconds: float = 0.6) -> float | None:
    load = HostLoad(seconds, device_pids=[pid])
    t0 = time.monotonic()
    load.sample(t0, 0.0)
    time.sleep(seconds)
    evidence = load.evidence(time.monotonic())
    load.close()
    return evidence.device_wait


@pytest.mark.exclusive
@pytest.mark.usefixtures("cpu0_hogs")
def test_a_starved_device_process_waited_and_a_stopped_one_did_not() -> None:
    starved, starving, stopped = _busy_child(), _busy_child(), _busy_child()
    try:
        os.sched_setaffinity(starved.pid, {0})  # one of four on CPU 0: waits ~3/4 of the time
        # Idle class on CPU 0: almost never runs, so its wait is mostly still under way,
        # not yet booked by the kernel.
        os.sched_setaffinity(starving.pid, {0})
        os.sched_setscheduler(starving.pid, os.SCHED_IDLE, os.sched_param(0))
        os.kill(stopped.pid, signal.SIGSTOP)
        waits = [_device_wait(child.pid) for child in (starved, starving, stopped)]
    finally:
        for child in (starved, starving, stopped):
            child.kill()
            child.wait()
    assert all(w is not None for w in waits)
    wait_starved, wait_starving, wait_stopped = waits
    assert wait_starved is not None and wait_starved > 0.6
    assert wait_starving is not None and wait_starving > 0.9
    assert wait_stopped == 0.0


def test_a_device_process_that_is_gone_waited_for_nothing() -> None:
    child = _busy_child()
    load = HostLoad(0.2, device_pids=[child.pid])
    load.sample(time.monotonic(), 0.0)
    child.kill()
    child.wait()
    time.sleep(0.2)
    evidence = load.evidence(time.monotonic())
    load.close()
    assert evidence.device_wait == 0.0


def _pty_round_trips(seconds: float, report: int) -> None:
    """In a SCHED_FIFO child: write a byte to a pty and wait until it can be read back,
    every 5 ms for ``seconds``; the longest wait [s] goes to the pipe ``report``."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(2))
    master, slave = pty.openpty()
    tty.setraw(slave)
    longest = 0.0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        sent = time.monotonic()
        os.write(master, b"x")
        select.select([slave], [], [], 2.0)
        os.read(slave, 16)
        longest = max(longest, time.monotonic() - sent)
        time.sleep(0.005)
    os.write(report, struct.pack("d", longest))


def _real_time_hogs(seconds: float) -> tuple[list[int], int]:
    """A SCHED_FIFO 1 process on every CPU, ready to spin for ``seconds`` and then exit by
    itself: everything normally scheduled waits, the kernel's workers included. They
    start together when the returned descriptor gets a byte for each (one write), so
    that no CPU is left free while the parent forks the next one on a loaded host."""
    cpus = range(os.cpu_count() or 1)
    go_read, go_write = os.pipe()
    ready_read, ready_write = os.pipe()
    pids = []
    for cpu in cpus:
        pid = os.fork()
        if pid == 0:
            try:
                os.sched_setaffinity(0, {cpu})
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
                os.write(ready_write, b"r")
                os.read(go_read, 1)
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    pass
            finally:
                os._exit(0)
        pids.append(pid)
    os.close(go_read)
    os.close(ready_write)
    for _ in cpus:
        os.read(ready_read, 1)
    os.close(ready_read)
    return pids, go_write


@pytest.mark.exclusive
@NEEDS_REAL_TIME
@pytest.mark.parametrize("starved", [False, True])
def test_a_pty_between_real_time_processes_waits_on_a_kernel_worker(starved: bool) -> None:
    """Both ends of a pty at real-time priority, yet its bytes arrive only once a kernel
    worker at normal priority has run: starve the normal processes and the transfer waits
    for all of it. HostLoad sees that worker wait (``gaitd sim`` blamed servos for it)."""
    window = 0.4
    load = HostLoad(window)
    read_end, write_end = os.pipe()
    trips = os.fork()
    if trips == 0:
        try:
            _pty_round_trips(window + 0.3, write_end)
        finally:
            os._exit(0)
    os.close(write_end)
    time.sleep(0.1)  # the round trips under way
    hogs, go = _real_time_hogs(window) if starved else ([], None)
    start = time.monotonic()
    load.sample(start, 0.0)
    if go is not None:
        os.write(go, b"g" * len(hogs))
        os.close(go)
    for pid in hogs:
        os.waitpid(pid, 0)
    time.sleep(max(0.0, start + window + 0.01 - time.monotonic()))
    evidence = load.evidence(time.monotonic())
    load.close()
    os.waitpid(trips, 0)
    with os.fdopen(read_end, "rb") as report:
        (longest,) = struct.unpack("d", report.read())
    assert evidence.transfer_wait is not None
    if starved:
        assert longest > window / 2, longest
        assert evidence.transfer_wait >= 0.5 and host_too_busy(evidence), evidence
    else:
        assert longest < window / 4, longest
        assert evidence.transfer_wait < 0.5, evidence


def _spinner_named(name: bytes) -> int:
    """A forked, normally scheduled process that spins under ``name`` (as the kernel names
    its workers); returned once renamed."""
    ready_read, ready_write = os.pipe()
    pid = os.fork()
    if pid == 0:
        try:
            ctypes.CDLL(None).prctl(15, name, 0, 0, 0)  # PR_SET_NAME
            os.write(ready_write, b"r")
            while True:
                pass
        finally:
            os._exit(0)
    os.close(ready_write)
    os.read(ready_read, 1)
    os.close(ready_read)
    return pid


@pytest.mark.exclusive
@NEEDS_REAL_TIME
def test_a_kernel_worker_started_within_the_window_counts_all_its_wait(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The kernel starts workers as it needs them (every few minutes while the suite runs
    on three workers): one first listed after the window's first reading started within
    the window, so its whole wait counts. Here the "worker" is a process of that name,
    listed where kthreadd's children are read, and starved by real-time hogs."""
    listing = tmp_path / "children"
    listing.write_text("")
    monkeypatch.setattr(hostload, "KERNEL_THREADS_PATH", str(listing))
    window = 0.4
    load = HostLoad(window)
    load.sample(time.monotonic(), 0.0)
    worker = _spinner_named(b"kworker/u99:0")
    try:
        listing.write_text(f"{worker}\n")
        hogs, go = _real_time_hogs(window)
        os.write(go, b"g" * len(hogs))
        os.close(go)
        for pid in hogs:
            os.waitpid(pid, 0)
        time.sleep(0.05)  # the worker runs again, and the kernel books the wait it ended
        evidence = load.evidence(time.monotonic())
    finally:
        load.close()
        os.kill(worker, signal.SIGKILL)
        os.waitpid(worker, 0)
    assert evidence.transfer_wait is not None and evidence.transfer_wait >= 0.5, evidence
