"""apply_realtime in a child process (it changes process-wide state: mlockall, gc.freeze).

The child reports, from the kernel's side, what actually changed: the scheduling policy of
the calling thread and of another thread, VmLck, the frozen object count, the timer slack.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
from typing import Any

import pytest

from firmware_host.realtime import RealtimeReport

_CHILD = textwrap.dedent(
    """
    import ctypes, dataclasses, gc, json, os, resource, subprocess, sys, threading
    from firmware_host.realtime import apply_realtime

    libc = ctypes.CDLL(None)
    mode, args = sys.argv[1], json.loads(sys.argv[2])

    def vm_locked_kb():
        for line in open("/proc/self/status"):
            if line.startswith("VmLck:"):
                return int(line.split()[1])

    def observe():
        return {
            "policy": os.sched_getscheduler(0),
            "locked_kb": vm_locked_kb(),
            "frozen": gc.get_freeze_count(),
            "slack_ns": libc.prctl(30, 0, 0, 0, 0),
        }

    if mode in ("unprivileged", "rlimit"):
        resource.setrlimit(resource.RLIMIT_RTPRIO, (args["rtprio"], args["rtprio"]))
        resource.setrlimit(resource.RLIMIT_MEMLOCK, (65536, 65536))
        if os.geteuid() == 0:  # leaving root drops CAP_SYS_NICE and CAP_IPC_LOCK
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
    before = observe()
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    out = {"before": before}
    if mode == "bad":
        out["errors"] = []
        for priority in args["priorities"]:
            try:
                apply_realtime(priority, True, True)
                out["errors"].append(None)
            except ValueError as err:
                out["errors"].append(str(err))
    else:
        report = apply_realtime(args["priority"], args["lock"], args["freeze"])
        out["report"] = dataclasses.asdict(report)
    out["after"] = observe()
    out["other_policy"] = os.sched_getscheduler(other.native_id)
    if mode == "privileged":
        child = subprocess.run(
            [sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
            capture_output=True, text=True, check=True,
        )
        out["child_policy"] = int(child.stdout)
    release.set()
    other.join()
    print(json.dumps(out))
    """
)


def _run_child(mode: str, **args: Any) -> dict[str, Any]:
    result = subprocess.run(
        [sys.executable, "-c", _CHILD, mode, json.dumps(args)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    out: dict[str, Any] = json.loads(result.stdout)
    return out


def _privileged() -> bool:
    soft_rt, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    soft_lock, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    return os.geteuid() == 0 or (soft_rt >= 10 and soft_lock == resource.RLIM_INFINITY)


@pytest.mark.skipif(
    not _privileged(),
    reason="needs root, or RLIMIT_RTPRIO ≥ 10 and unlimited RLIMIT_MEMLOCK, to be granted it",
)
def test_with_privileges_the_calling_thread_alone_becomes_fifo_and_memory_is_locked() -> None:
    out = _run_child("privileged", priority=10, lock=True, freeze=True)
    report = RealtimeReport(**out["report"])
    assert (report.priority, report.memory_locked, report.gc_frozen) == (10, True, True)
    assert report.warning is None
    assert report.timer_slack_ns <= 1  # recent kernels report 0 slack for RT threads
    assert out["before"]["policy"] == os.SCHED_OTHER
    assert out["after"]["policy"] == os.SCHED_FIFO | os.SCHED_RESET_ON_FORK
    assert out["other_policy"] == os.SCHED_OTHER  # only the calling thread
    # Nor anything it starts later (a recorder, a simulator, a test's CPU hog).
    assert out["child_policy"] == os.SCHED_OTHER
    assert out["before"]["locked_kb"] == 0
    assert out["after"]["locked_kb"] > 1000  # the interpreter's pages, at least
    assert out["before"]["frozen"] == 0 < out["after"]["frozen"]
    assert out["after"]["slack_ns"] == report.timer_slack_ns


def test_without_privileges_it_runs_on_with_one_clear_warning() -> None:
    out = _run_child("unprivileged", rtprio=0, priority=80, lock=True, freeze=True)
    report = RealtimeReport(**out["report"])
    assert report.priority is None
    assert not report.memory_locked
    assert report.gc_frozen
    assert report.warning is not None
    assert report.warning.startswith("real-time set-up incomplete, running on: ")
    assert "SCHED_FIFO priority 80 not permitted" in report.warning
    assert "LimitRTPRIO=80" in report.warning
    assert "memory not locked (RLIMIT_MEMLOCK is 65536 bytes" in report.warning
    assert "LimitMEMLOCK=infinity" in report.warning
    assert "\n" not in report.warning
    assert out["after"]["policy"] == os.SCHED_OTHER
    assert out["after"]["locked_kb"] == 0
    assert out["after"]["frozen"] > 0  # what needs no privilege is still done
    assert out["before"]["slack_ns"] == 50_000
    assert out["after"]["slack_ns"] == report.timer_slack_ns == 1


@pytest.mark.skipif(
    resource.getrlimit(resource.RLIMIT_RTPRIO)[1] < 10,
    reason="the unit's LimitRTPRIO= path: needs a hard RLIMIT_RTPRIO ≥ 10 on this host",
)
def test_an_rtprio_limit_grants_fifo_up_to_the_limit_to_an_ordinary_user() -> None:
    granted = _run_child("rlimit", rtprio=10, priority=10, lock=False, freeze=False)
    assert granted["report"]["priority"] == 10
    assert granted["after"]["policy"] == os.SCHED_FIFO
    refused = _run_child("rlimit", rtprio=10, priority=11, lock=False, freeze=False)
    assert refused["report"]["priority"] is None
    assert "RLIMIT_RTPRIO is 10" in refused["report"]["warning"]


def test_nothing_requested_changes_nothing_but_the_timer_slack() -> None:
    out = _run_child("privileged", priority=None, lock=False, freeze=False)
    assert out["report"] == {
        "priority": None,
        "memory_locked": False,
        "gc_frozen": False,
        "timer_slack_ns": 1,
        "warning": None,
    }
    assert out["after"]["policy"] == out["before"]["policy"] == os.SCHED_OTHER
    assert out["after"]["locked_kb"] == 0
    assert out["after"]["frozen"] == 0


def test_a_bad_priority_is_a_clear_error_and_changes_nothing() -> None:
    bad = [0, 100, -1, True, 50.0, "50"]
    out = _run_child("bad", priorities=bad)
    for priority, error in zip(bad, out["errors"], strict=True):
        assert error is not None, priority
        assert error.startswith("real-time priority must be an integer 1..99 (SCHED_FIFO), got ")
    assert out["after"] == out["before"]


@pytest.mark.skipif(not _privileged(), reason="needs the privilege to be granted SCHED_FIFO")
def test_a_process_that_ran_the_service_in_process_is_not_left_real_time() -> None:
    code = textwrap.dedent(
        """
        import os
        from firmware_host.realtime import apply_realtime, scheduling_restored
        with scheduling_restored():
            apply_realtime(10, False, False)
            inside = os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK
        print(inside, os.sched_getscheduler(0))
        """
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, check=True)
    assert [int(v) for v in result.stdout.split()] == [os.SCHED_FIFO, os.SCHED_OTHER]
