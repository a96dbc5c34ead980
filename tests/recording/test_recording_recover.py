"""Torn files (issue 7): a service killed mid-run, truncation anywhere, damaged chunks,
in-place recovery at start, and clear refusals of what is not a recording."""

from __future__ import annotations

import io
import json
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TICKS, Recorded
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from firmware_host.cli import main
from firmware_host.recording.reader import RecordingError, read_recording
from firmware_host.recording.recover import is_torn, recover, recover_torn_files

DRIVER = Path(__file__).with_name("recording_driver.py")


@pytest.mark.slow
def test_sigkill_mid_run_then_recover_keeps_99_percent_of_the_ticks(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    torn = tmp_path / "killed.mcap"
    # the driver plays the service at 500 Hz for 10 s (the run), then SIGKILLs
    # itself and its recorder together (its process group), as a power cut would
    run = subprocess.run([sys.executable, str(DRIVER), str(torn), "hexapod", "10", "500",
                          "group"],
                         capture_output=True, text=True, timeout=120, start_new_session=True,
                         check=False)
    assert run.returncode == -signal.SIGKILL, run.stderr
    written, in_pipe = (int(v) for v in run.stdout.split())
    assert is_torn(torn)
    with pytest.raises(RecordingError, match="gaitd log recover"):
        read_recording(torn)
    out = tmp_path / "recovered.mcap"
    assert main(["log", "recover", str(torn), "-o", str(out)]) == 3  # lossy, but kept
    assert "was torn" in capsys.readouterr().out
    ticks = read_recording(out).ticks
    # Ticks still in the pipe at the kill die with the kernel's buffer, not the file; on
    # a quiet machine there are none, on this shared one the recorder can fall behind.
    assert len(ticks) >= 0.99 * (written - in_pipe), f"{len(ticks)} of {written}, {in_pipe} unread"
    assert ticks.tick[0] == 0 and (np.diff(ticks.tick) > 0).all()
    if written == 5000:  # nothing dropped: the file is a clean prefix of the run
        assert ticks.tick.tolist() == list(range(len(ticks)))


@pytest.mark.slow
def test_a_killed_service_leaves_its_recorder_to_finish_the_file(tmp_path: Path) -> None:
    path = tmp_path / "orphan.mcap"
    run = subprocess.run([sys.executable, str(DRIVER), str(path), "quadruped", "1", "250",
                          "self"], capture_output=True, text=True, timeout=120,
                         start_new_session=True, check=False)
    assert run.returncode == -signal.SIGKILL, run.stderr
    written = int(run.stdout.split()[0])
    deadline = time.monotonic() + 20.0
    while is_torn(path) and time.monotonic() < deadline:  # end of file on its pipe
        time.sleep(0.05)
    got = read_recording(path)
    assert len(got.ticks) == written == 250
    assert "recording closed" not in " ".join(log.message for log in got.logs)


def test_truncation_anywhere_recovers_a_valid_prefix(recorded: dict[str, Recorded],
                                                     tmp_path: Path) -> None:
    source = recorded["hexapod"].path
    data = source.read_bytes()
    previous = -1
    for fraction in (0.02, 0.1, 0.25, 0.33, 0.5, 0.61, 0.75, 0.9, 0.97, 0.999):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        out = tmp_path / f"out-{fraction}.mcap"
        report = recover(cut, out)
        with out.open("rb") as stream:  # the rebuilt file is complete and indexed
            summary = make_reader(stream).get_summary()
            assert summary is not None
        got = read_recording(out)
        assert got.description_toml == (recorded["hexapod"].toml if report.attachments
                                        else None)
        n = len(got.ticks)
        assert got.ticks.tick.tolist() == list(range(n))
        assert n >= previous  # more file, never fewer ticks
        assert n == TICKS or not report.complete  # complete only if cut in the summary
        previous = n
    assert previous > 0.9 * TICKS


def test_a_complete_file_is_copied_losslessly(recorded: dict[str, Recorded],
                                             tmp_path: Path) -> None:
    source = recorded["quadruped"].path
    report = recover(source, tmp_path / "copy.mcap")
    assert report.complete and report.tail_bytes == 0 and report.damaged_chunks == 0
    original, copy = read_recording(source), read_recording(tmp_path / "copy.mcap")
    assert copy.channel_counts == original.channel_counts
    assert (copy.ticks.target == original.ticks.target).all()
    assert main(["log", "recover", str(source), "-o", str(tmp_path / "again.mcap")]) == 0


def _one_big_chunk(messages: int) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=1 << 22, compression=CompressionType.ZSTD)
    writer.start()
    schema = writer.register_schema("x", "jsonschema", b"{}")
    channel = writer.register_channel("/x", "json", schema)
    for i in range(messages):
        writer.add_message(channel, i, json.dumps({"i": i, "pad": "p" * 100}).encode(), i)
    writer.finish()
    return stream.getvalue()


def _chunk_span(data: bytes) -> tuple[int, int]:
    """Where the first chunk record's body starts and ends."""
    pos = 8
    while True:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x06:
            return pos + 9, pos + 9 + length
        pos += 9 + length


def test_a_torn_chunk_gives_up_its_complete_messages(tmp_path: Path) -> None:
    data = _one_big_chunk(3000)
    begin, end = _chunk_span(data)
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: (begin + 3 * end) // 4])  # three quarters into the only chunk
    report = recover(torn, tmp_path / "out.mcap")
    assert report.damaged_chunks == 1 and 0 < report.messages < 3000
    with (tmp_path / "out.mcap").open("rb") as stream:
        kept = [json.loads(m.data)["i"] for _s, _c, m in make_reader(stream).iter_messages()]
    assert kept == list(range(report.messages))  # a prefix, every message intact


def test_a_chunk_failing_its_crc_is_dropped_whole(tmp_path: Path) -> None:
    corrupt = bytearray(_one_big_chunk(3000))
    begin, end = _chunk_span(bytes(corrupt))
    corrupt[(begin + end) // 2] ^= 0xFF  # one flipped byte inside the compressed chunk
    (tmp_path / "corrupt.mcap").write_bytes(bytes(corrupt))
    report = recover(tmp_path / "corrupt.mcap", tmp_path / "out.mcap")
    assert report.damaged_chunks == 1 and not report.complete
    assert report.messages == 0  # it cannot vouch for any of its messages


def test_torn_files_of_a_directory_are_recovered_in_place(recorded: dict[str, Recorded],
                                                          tmp_path: Path) -> None:
    complete = tmp_path / "complete.mcap"
    shutil.copy(recorded["hexapod"].path, complete)
    before = complete.read_bytes()
    torn = tmp_path / "torn.mcap"
    data = recorded["quadruped"].path.read_bytes()
    torn.write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.mcap").write_bytes(b"not an mcap file at all")
    (tmp_path / "notes.txt").write_text("left alone")
    reports = {Path(r.source).name: r for r in recover_torn_files(tmp_path)}
    assert set(reports) == {"torn.mcap", "garbage.mcap"}
    assert reports["torn.mcap"].error is None and not is_torn(torn)
    assert len(read_recording(torn).ticks) > 0
    assert "not an MCAP file" in (reports["garbage.mcap"].error or "")
    assert (tmp_path / "garbage.mcap.unreadable").exists()
    assert complete.read_bytes() == before and (tmp_path / "notes.txt").exists()
    assert recover_torn_files(tmp_path) == []  # nothing left to do


@pytest.mark.parametrize("content", [b"", b"hello, not mcap", b"\x89MCAP0\r"])
def test_what_is_not_mcap_is_refused_clearly(tmp_path: Path, content: bytes,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    with pytest.raises(RecordingError, match="not an MCAP file"):
        recover(bad, tmp_path / "out.mcap")
    assert main(["log", "recover", str(bad)]) == 1
    assert "not an MCAP file" in capsys.readouterr().err
    assert main(["log", "info", str(bad)]) == 1
    assert "bad.mcap" in capsys.readouterr().err


def test_recover_refuses_a_missing_file_and_writing_over_its_source(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "recover", str(tmp_path / "missing.mcap")]) == 1
    assert "No such file" in capsys.readouterr().err
    other = tmp_path / "x.mcap"
    other.write_bytes(_one_big_chunk(3))
    assert main(["log", "recover", str(other), "-o", str(other)]) == 1
    assert "must differ" in capsys.readouterr().err
    assert not (tmp_path / "missing.recovered.mcap").exists()


def test_the_reader_refuses_an_mcap_file_that_gaitd_did_not_write(tmp_path: Path) -> None:
    plain = tmp_path / "plain.mcap"
    plain.write_bytes(_one_big_chunk(3))
    with pytest.raises(RecordingError, match="not a gaitd recording"):
        read_recording(plain)
