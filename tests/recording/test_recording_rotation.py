"""Files rotate by size and by time; every file stands alone; no tick lost or doubled."""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from pathlib import Path

from recording_driver import SyntheticLoop

from firmware_host.recording.messages import log_message
from firmware_host.recording.reader import read_recording
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.records import RecordLayout
from firmware_host.recording.sink import McapSink, SinkConfig

Start = Callable[..., Recorder]


def _feed(rec: Recorder, ticks: int, rate: float) -> None:
    assert SyntheticLoop(rec._codec.layout, "tripod", rate).run(rec, ticks) == ticks


def _check_series(files: tuple[str, ...], ticks: int, toml: str) -> None:
    seen: list[int] = []
    for index, name in enumerate(files):
        got = read_recording(name)
        assert got.file_index == index and got.description_toml == toml  # each stands alone
        assert got.robot_id == "hexapod"
        # the last file may hold only the closing log if the run ended as a file did
        assert len(got.ticks) > 0 or index == len(files) - 1
        seen += got.ticks.tick.tolist()
    assert seen == list(range(ticks))


def test_files_rotate_by_size(start_recorder: Start, tmp_path: Path,
                              hexapod: tuple[object, str]) -> None:
    rec = start_recorder(tmp_path / "run.mcap", rotate_bytes=60_000, chunk_size=16_384)
    _feed(rec, 1500, 1000.0)
    summary = rec.close()
    assert summary.error is None and len(summary.files) >= 3
    names = [Path(f).name for f in summary.files]
    assert names[:3] == ["run.mcap", "run.001.mcap", "run.002.mcap"]
    for name in summary.files[:-1]:
        assert 60_000 <= Path(name).stat().st_size < 60_000 + 64_000  # one chunk of slack
    _check_series(summary.files, 1500, hexapod[1])


def test_files_rotate_by_time(start_recorder: Start, tmp_path: Path,
                              hexapod: tuple[object, str]) -> None:
    rec = start_recorder(tmp_path, rotate_seconds=0.4)
    _feed(rec, 600, 500.0)  # 1.2 s
    summary = rec.close()
    assert summary.error is None and 2 <= len(summary.files) <= 5
    first = Path(summary.files[0]).name
    assert re.fullmatch(r"hexapod_\d{8}T\d{6}Z\.mcap", first), first
    assert Path(summary.files[1]).name == first.replace(".mcap", ".001.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        Path(f).name for f in summary.files)
    _check_series(summary.files, 600, hexapod[1])


def test_a_file_rotates_within_one_chunk_even_when_a_long_backlog_is_written_at_once(
    tmp_path: Path, hexapod: tuple[RecordLayout, str]
) -> None:
    """A starved recorder process drains seconds of frames before it next calls
    ``service()``: the size bound must hold per chunk written, not per batch."""
    layout, toml = hexapod
    sink = McapSink(SinkConfig(str(tmp_path / "run.mcap"), layout, toml, "test", 0,
                               rotate_bytes=60_000, rotate_seconds=1e9, chunk_size=16_384))
    for k in range(3000):  # one backlog, no service() in between; ~300 kB compressed
        text = hashlib.sha256(str(k).encode()).hexdigest() * 2
        sink.write("/log", k * 1000, log_message(k * 1000, 2, "test", text))
    sink.service()
    sink.close()
    assert len(sink.files) >= 3
    for name in sink.files[:-1]:
        assert 60_000 <= Path(name).stat().st_size < 60_000 + 64_000  # one chunk of slack
    assert sum(len(read_recording(name).logs) for name in sink.files) == 3000


def test_files_rotate_by_log_time_even_when_a_long_backlog_is_written_at_once(
    tmp_path: Path, hexapod: tuple[RecordLayout, str]
) -> None:
    """A starved recorder writes 1.2 s of the run in one go: the files still cut it into
    0.4 s spans of log time, not by when the recorder got round to it."""
    layout, toml = hexapod
    sink = McapSink(SinkConfig(str(tmp_path / "run.mcap"), layout, toml, "test", 0,
                               rotate_bytes=1 << 40, rotate_seconds=0.4, chunk_size=16_384))
    for k in range(600):  # 1.2 s at 500 Hz, no service() in between
        sink.write("/log", k * 2_000_000, log_message(k * 2_000_000, 2, "test", f"tick {k}"))
    sink.close()
    spans = []
    for name in sink.files:
        times = [log.t for log in read_recording(name).logs]
        spans.append((min(times), max(times)))
    assert len(sink.files) == 3
    assert all(last - first < 0.4 for first, last in spans), spans
    assert sum(len(read_recording(name).logs) for name in sink.files) == 600
