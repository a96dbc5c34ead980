"""systemd's view of the service: READY before WATCHDOG, pings often enough, SIGTERM walks
the robot down and exits 0."""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from simrun import run_sim, shipped, tolerant_copy

from firmware_host.service import Service, walk_when_standing
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking


def test_sd_notify_ready_before_watchdog_and_pings_twice_per_interval(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "notify.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(str(path))
        sock.settimeout(0.01)
        monkeypatch.setenv("NOTIFY_SOCKET", str(path))
        monkeypatch.setenv("WATCHDOG_USEC", "600000")  # WatchdogSec=0.6
        monkeypatch.setenv("WATCHDOG_PID", str(os.getpid()))
        received: list[tuple[float, str]] = []
        done = threading.Event()

        def listen() -> None:  # as systemd does: every message stamped when it arrives
            while not done.is_set():
                with contextlib.suppress(TimeoutError):
                    received.append((time.monotonic(), sock.recv(4096).decode()))

        listener = threading.Thread(target=listen, name="notify-listener")
        listener.start()
        try:
            run_sim(shipped("quadruped"), duration=3.0, script=walk_when_standing("walk"))
        finally:
            time.sleep(0.05)
            done.set()
            listener.join()
    texts = [t for _, t in received]
    first_ready = next(i for i, t in enumerate(texts) if "READY=1" in t)
    pings = [when for when, t in received if "WATCHDOG=1" in t]
    assert first_ready < texts.index(next(t for t in texts if "WATCHDOG=1" in t))
    gaps = [b - a for a, b in itertools.pairwise(pings)]
    assert len(pings) >= 8 and max(gaps) <= 0.3 + 0.05  # ≥ 2 pings per 0.6 s
    assert any("STATUS=mode walk" in t for t in texts)
    assert "STOPPING=1" in texts[-1] or any("STOPPING=1" in t for t in texts)


def test_sigterm_mid_walk_walks_down_unloads_and_the_loop_returns() -> None:
    sent: dict[str, float] = {}

    def during(robot: SimulatedRobot, service: Service) -> None:
        if service.mode.value == "walk" and "at" not in sent and service.t > 3.0:
            sent["at"] = service.t
            os.kill(os.getpid(), signal.SIGTERM)

    run = run_sim(
        shipped("hexapod"), duration=60.0, script=walk_when_standing("tripod"), during=during
    )
    order = [m for _, m in run.modes]
    assert order[order.index("walk") :] == ["walk", "stopping", "stand", "rest"]
    assert run.summary.final_mode == "unloaded" and all(run.limp_at_end)
    assert run.modes[-1][0] - run.modes[0][0] < 20.0


def test_gaitd_sim_exits_zero_on_sigterm(tmp_path: Path) -> None:
    config = tolerant_copy("quadruped", tmp_path)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "firmware_host.cli",
            "sim",
            "--config",
            str(config),
            "--duration",
            "120",
            "--no-network",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        seen = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            seen.append(line)
            if "mode stand -> walk" in line:
                break
        else:
            pytest.fail("never started walking:\n" + "".join(seen))
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "mode rest -> unloaded" in err
    assert "final mode unloaded" in out
