"""The loop side of recording: bad input changes nothing, and the loop never waits,
whatever the recorder does (stalls, dies, runs out of disk, cannot write at all)."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from recording_driver import SyntheticLoop

from firmware_host.recording.info import summarize
from firmware_host.recording.reader import read_recording
from firmware_host.recording.recorder import PIPE_BYTES, Recorder
from firmware_host.recording.recover import recover

# Generous: a blocked write would hang for good, so anything short of that passes.
NEVER_BLOCKS_S = 0.25
WAIT_S = 20.0

Start = Callable[..., Recorder]


def _loop(rec: Recorder, rate: float = 500.0) -> SyntheticLoop:
    return SyntheticLoop(rec._codec.layout, "tripod", rate)


def _slowest_tick(rec: Recorder, loop: SyntheticLoop, ticks: int, start: int = 0
                  ) -> tuple[int, float]:
    """Feed back to back; (accepted, slowest single call [s])."""
    accepted, slowest = 0, 0.0
    for k in range(start, start + ticks):
        values = loop.tick_values(k)
        tick, t = values.pop("tick"), values.pop("t")
        began = time.perf_counter()
        accepted += rec.tick(tick, t, **values)
        slowest = max(slowest, time.perf_counter() - began)
    return accepted, slowest


def test_bad_tick_input_is_refused_and_changes_nothing(start_recorder: Start,
                                                       tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "bad.mcap")
    loop = _loop(rec)
    assert loop.run(rec, 5, paced=False) == 5
    good = loop.tick_values(5)
    tick, t = good.pop("tick"), good.pop("t")
    cases: list[tuple[dict[str, object], type[Exception], str]] = [
        ({"target": np.zeros(17)}, ValueError, "target has 17 values"),
        ({"support": [True] * 7}, ValueError, "support has 7 values"),
        ({"attitude": (0.1, 0.2)}, ValueError, "roll, pitch, yaw"),
        ({"dt": "0.002"}, ValueError, "must be numbers"),
        ({"command": ["gait", "trot"], "mode": "new"}, TypeError, "command must be a mapping"),
    ]
    for change, error, match in cases:
        with pytest.raises(error, match=match):
            rec.tick(tick, t, **{**good, **change})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tick must be an int >= 0"):
        rec.tick(-1, t, **good)
    assert rec.dropped == 0
    assert rec.tick(tick, t, **good)
    summary = rec.close()
    assert (summary.ticks_sent, summary.ticks_recorded, summary.dropped) == (6, 6, 0)
    assert summary.sent == summary.recorded == 7  # and the status of tick 0
    got = read_recording(tmp_path / "bad.mcap").ticks
    assert got.tick.tolist() == list(range(6))
    assert set(got.mode) == {"standup"}  # the refused "new" mode never reached the file


def test_bad_command_status_and_log_input_is_refused(start_recorder: Start,
                                                     tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "bad.mcap")
    with pytest.raises(TypeError, match="verb must be a string"):
        rec.command(0.0, 3, {}, {"ok": True})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="args a mapping"):
        rec.command(0.0, "walk", ["x"], {"ok": True})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="bool 'ok'"):
        rec.command(0.0, "walk", {}, {"result": "fine"})
    with pytest.raises(TypeError, match="status must be a mapping"):
        rec.status(0.0, "walking")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="log level"):
        rec.log(0.0, "loud", "x", "y")
    with pytest.raises(TypeError, match="name and message"):
        rec.log(0.0, "info", "x", 3)  # type: ignore[arg-type]
    assert rec.command(0.1, "walk", {"gait": "tripod"}, {"ok": True})
    summary = rec.close()
    assert (summary.sent, summary.dropped, summary.recorded) == (1, 0, 1)
    got = read_recording(tmp_path / "bad.mcap")
    assert [c.verb for c in got.commands] == ["walk"] and not got.statuses
    assert {log.name for log in got.logs} == {"gaitd.recorder"}


def test_bad_start_options_are_refused(hexapod: tuple[object, str], tmp_path: Path) -> None:
    layout, toml = hexapod
    for option in ("rotate_bytes", "rotate_seconds", "chunk_size"):
        with pytest.raises(ValueError, match=option):
            Recorder.start(tmp_path, layout, toml, "v", **{option: 0})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="RecordLayout"):
        Recorder.start(tmp_path, ("r", ("a",)), toml, "v")  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())


def test_close_is_idempotent_and_a_closed_recorder_refuses_records(start_recorder: Start,
                                                                   tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "c.mcap")
    first = rec.close()
    assert rec.close() is first and first.error is None
    with pytest.raises(RuntimeError, match="closed"):
        rec.log(0.0, "info", "x", "y")
    with pytest.raises(RuntimeError, match="closed"):
        _loop(rec).run(rec, 1, paced=False)


@pytest.mark.slow  # seconds of a real recorder process behind a 1 kHz loop
def test_a_stalled_recorder_never_blocks_the_loop(start_recorder: Start, tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "stall.mcap")
    loop = _loop(rec)
    assert loop.run(rec, 50) == 50
    os.kill(rec.pid, signal.SIGSTOP)
    try:
        accepted, slowest = _slowest_tick(rec, loop, 4000, start=50)  # > 1 MiB of ticks
    finally:
        os.kill(rec.pid, signal.SIGCONT)
    assert slowest < NEVER_BLOCKS_S
    assert 0 < accepted < 4000 and rec.dropped == 4000 - accepted
    assert rec.backlog > PIPE_BYTES // 2
    deadline = time.monotonic() + WAIT_S
    while rec.backlog and time.monotonic() < deadline:
        time.sleep(0.01)
    assert loop.run(rec, 20, start=4050) == 20  # room again once the recorder drained
    summary = rec.close()
    assert summary.error is None and summary.dropped == 4000 - accepted
    assert summary.ticks_recorded == summary.ticks_sent == 70 + accepted
    got = read_recording(tmp_path / "stall.mcap")
    assert len(got.ticks) == 70 + accepted
    warnings = [log.message for log in got.logs if log.level == 3]
    assert any(f"{summary.dropped} so far" in text for text in warnings)
    assert any(f"{summary.dropped} could not be taken" in text for text in warnings)
    info = summarize(got)
    assert info.missing_ticks == summary.dropped and info.gaps >= 1


@pytest.mark.slow  # seconds of a real recorder process behind a 1 kHz loop
def test_an_unwritable_directory_leaves_the_loop_running(start_recorder: Start,
                                                         tmp_path: Path) -> None:
    (tmp_path / "plain-file").write_text("not a directory")
    rec = start_recorder(tmp_path / "plain-file" / "recordings")
    assert rec.error is not None and "Not a directory" in rec.error
    loop = _loop(rec)
    accepted, slowest = _slowest_tick(rec, loop, 300)
    assert slowest < NEVER_BLOCKS_S
    summary = rec.close()
    assert summary.error == rec.error and summary.recorded == 0 and summary.files == ()
    assert summary.sent == accepted and summary.sent + summary.dropped == 300
    assert summary.lost == summary.sent  # handed over before the recorder gave up: counted


@pytest.mark.slow  # seconds of a real recorder process behind a 1 kHz loop
def test_a_full_disk_stops_the_recorder_not_the_loop(start_recorder: Start,
                                                     tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    rec = start_recorder(path)
    deadline = time.monotonic() + WAIT_S
    while not path.exists() and time.monotonic() < deadline:  # the child opens it
        time.sleep(0.01)
    limit = path.stat().st_size + 48_000
    resource.prlimit(rec.pid, resource.RLIMIT_FSIZE, (limit, limit))
    loop = _loop(rec, rate=1000.0)
    k, deadline = 0, time.monotonic() + WAIT_S
    while rec.error is None and time.monotonic() < deadline:
        loop.run(rec, 100, start=k)
        k += 100
    assert rec.error is not None and "File too large" in rec.error, rec.error
    accepted, slowest = _slowest_tick(rec, loop, 200, start=k)
    assert accepted == 0 and slowest < NEVER_BLOCKS_S  # the loop goes on; counters count
    assert rec.dropped >= 200
    summary = rec.close()
    assert summary.files == (str(path),) and summary.error == rec.error
    assert summary.sent + summary.dropped == k + 200 + loop.event_count(0, k)
    assert path.stat().st_size <= limit
    report = recover(path, tmp_path / "full.recovered.mcap")
    recovered = read_recording(tmp_path / "full.recovered.mcap")
    assert report.topics["/tick"] == len(recovered.ticks) > 0
    assert recovered.ticks.tick.tolist() == list(range(len(recovered.ticks)))


def test_a_killed_recorder_is_reported_and_the_loop_goes_on(start_recorder: Start,
                                                            tmp_path: Path) -> None:
    rec = start_recorder(tmp_path / "killed.mcap")
    loop = _loop(rec)
    assert loop.run(rec, 100) == 100
    os.kill(rec.pid, signal.SIGKILL)
    deadline = time.monotonic() + WAIT_S
    while rec.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.error is not None and "died" in rec.error
    accepted, slowest = _slowest_tick(rec, loop, 100, start=100)
    assert accepted == 0 and rec.dropped == 100 and slowest < NEVER_BLOCKS_S
    summary = rec.close()
    assert summary.error == rec.error
    assert summary.sent == 100 + loop.event_count(0, 100)


def test_the_recorder_does_not_inherit_real_time_priority(tmp_path: Path) -> None:
    # a service whose loop thread runs SCHED_FIFO, starting its recorder
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from recording_driver import SOFTWARE, robot_layout
        from firmware_host.recording.recorder import Recorder
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        except PermissionError:
            print("no permission"); raise SystemExit
        layout, toml = robot_layout("quadruped")
        rec = Recorder.start({str(tmp_path / "rt.mcap")!r}, layout, toml, SOFTWARE)
        print(os.sched_getscheduler(rec.pid) == os.SCHED_OTHER, rec.close().error)
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    if run.stdout.strip() == "no permission":
        pytest.skip("SCHED_FIFO not permitted here")
    assert run.stdout.split() == ["True", "None"]
