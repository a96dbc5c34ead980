"""Whether a silent device is the host's fault (issue 11 item 3): the decision with numbers,
the numbers from real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from firmware_host.hostload import HostEvidence, HostLoad, describe, host_too_busy

WINDOW = 0.1


@pytest.mark.parametrize(
    ("lateness", "device_wait", "pressure", "busy"),
    [
        (0.0, None, None, False),  # nothing known: blame the device
        (0.05, None, None, True),  # the loop woke half the window late
        (0.049, None, None, False),
        (0.06, 0.0, 0.0, True),  # a late loop excuses the device whatever else is known
        (0.001, 0.6, 1.0, True),  # the device process waited for a CPU most of the window
        (0.001, 0.5, 0.0, True),
        (0.001, 0.1, 1.0, False),  # saturated host, but the device was not waiting: its fault
        (0.001, 0.0, 1.0, False),  # a stopped or killed device process waits for nothing
        (0.001, None, 0.5, True),  # devices unmeasured: host-wide pressure decides
        (0.001, None, 0.49, False),
        (0.001, None, None, False),  # no PSI on this kernel
    ],
)
def test_host_too_busy(
    lateness: float, device_wait: float | None, pressure: float | None, busy: bool
) -> None:
    assert host_too_busy(HostEvidence(WINDOW, lateness, device_wait, pressure)) is busy


@pytest.mark.parametrize("window", [0.0, -0.1, float("nan")])
def test_a_window_that_is_not_positive_is_refused(window: float) -> None:
    with pytest.raises(ValueError, match="window_s must be positive"):
        host_too_busy(HostEvidence(window, 0.0))
    with pytest.raises(ValueError, match="window_s must be positive"):
        HostLoad(window)


def test_describe_names_every_number_it_has() -> None:
    text = describe(HostEvidence(WINDOW, 0.0021, 0.81, 0.97))
    assert text == (
        "loop up to 2.1 ms late, a device thread waited 81% of the time for a CPU, "
        "CPU pressure 97%"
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
