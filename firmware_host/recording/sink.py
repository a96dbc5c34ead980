"""The MCAP files of a recording: naming, rotation, flushing (issue 7, docs/ref/runtime.md §2).

Runs in the recorder process only. Every file is self-contained: header, the five
channels of ``schemas.CHANNELS``, a ``gaitd`` metadata record (robot id, software
version, start time, joint and leg order, file index) and the robot description TOML as
the attachment ``robot.toml``, so that replay can rebuild the controller from one file.

Crash safety (docs/ref/runtime.md §2.3): ZSTD chunks close at ``chunk_size`` bytes or
:data:`FLUSH_INTERVAL_S` after their first message, whichever comes first, and are
handed to the kernel at once, so a killed recorder loses at most that open chunk;
:data:`FSYNC_INTERVAL_S` bounds what a power loss takes from the page cache.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from firmware_host.recording.records import RecordLayout
from firmware_host.recording.schemas import CHANNELS, schema_bytes

FLUSH_INTERVAL_S = 0.025
FSYNC_INTERVAL_S = 1.0
DESCRIPTION_ATTACHMENT = "robot.toml"
METADATA_NAME = "gaitd"


@dataclass(frozen=True)
class SinkConfig:
    """Where and how to write. ``target`` is a ``.mcap`` path (continuations are named
    ``<stem>.001.mcap``, ...) or a directory (files ``<robot>_<UTC start>.mcap``).
    ``start_ns`` is the wall-clock time of loop time 0 [ns since the epoch]; sizes are
    bytes, ``rotate_seconds`` seconds of log time: a file holds that span of the run, however
    late a starved recorder writes it."""

    target: str
    layout: RecordLayout
    description_toml: str
    software_version: str
    start_ns: int
    rotate_bytes: int
    rotate_seconds: float
    chunk_size: int


class McapSink:
    """Writes JSON messages to a rotating series of MCAP files."""

    def __init__(self, config: SinkConfig) -> None:
        self._config = config
        self.files: list[str] = []
        self.counts: dict[str, int] = dict.fromkeys(CHANNELS, 0)
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._sequence = 0
        self._chunk_open_since: float | None = None
        self._file_first_ns: int | None = None  # log time of the open file's first message
        self._last_fsync = 0.0
        self._open_next()

    def write(self, topic: str, ns: int, message: dict[str, Any]) -> None:
        """Add one message to the current file (``ns``: log time, ns since the epoch)."""
        first = self._file_first_ns
        if first is not None and ns - first >= self._config.rotate_seconds * 1e9:
            self._finish()
            self._open_next()
        if self._file_first_ns is None:
            self._file_first_ns = ns
        assert self._writer is not None and self._stream is not None
        self._sequence += 1
        data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
        self._writer.add_message(self._channels[topic], log_time=ns, data=data,
                                 publish_time=ns, sequence=self._sequence)
        self.counts[topic] += 1
        if self._stream.tell() >= self._config.rotate_bytes:
            # Here, not only in service(): a recorder that was starved of CPU drains a
            # long backlog before its next service(), and the file would outgrow its size
            # by that whole backlog instead of by one chunk.
            self._finish()
            self._open_next()
        elif self._chunk_open_since is None:
            self._chunk_open_since = time.monotonic()

    def seconds_to_flush(self) -> float:
        """How long the open chunk may still wait before :meth:`service` must run."""
        if self._chunk_open_since is None:
            return FLUSH_INTERVAL_S
        return max(0.0, self._chunk_open_since + FLUSH_INTERVAL_S - time.monotonic())

    def service(self) -> None:
        """Hand written chunks to the kernel; close a chunk that has waited too long;
        fsync now and then; rotate when the file is big enough. Call after each
        batch of messages and whenever :meth:`seconds_to_flush` has passed."""
        assert self._writer is not None and self._stream is not None
        now = time.monotonic()
        if self._chunk_open_since is not None and now - self._chunk_open_since >= FLUSH_INTERVAL_S:
            self._writer.flush()
            self._chunk_open_since = None
        self._stream.flush()
        if now - self._last_fsync >= FSYNC_INTERVAL_S:
            os.fsync(self._stream.fileno())
            self._last_fsync = now
        if self._stream.tell() >= self._config.rotate_bytes:
            self._finish()
            self._open_next()

    def close(self) -> None:
        """Finish the current file (summary, footer) and fsync it. Idempotent."""
        if self._writer is not None:
            self._finish()

    def abandon(self) -> None:
        """Close the file without finishing it, after a write failed (disk full): what
        reached the disk stays there for ``gaitd log recover``."""
        stream, self._stream, self._writer = self._stream, None, None
        if stream is not None:
            with contextlib.suppress(OSError):  # the buffer cannot be written; fd is closed
                stream.close()

    def _finish(self) -> None:
        assert self._writer is not None and self._stream is not None
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._writer, self._stream = None, None
        self._chunk_open_since = None

    def _next_path(self) -> tuple[Path, str]:
        config = self._config
        index = len(self.files)
        target = Path(config.target)
        if target.suffix == ".mcap":
            target.parent.mkdir(parents=True, exist_ok=True)
            name = target.name if index == 0 else f"{target.stem}.{index:03d}.mcap"
            return target.with_name(name), "wb"
        target.mkdir(parents=True, exist_ok=True)
        if index == 0:
            stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(config.start_ns / 1e9))
            return target / f"{config.layout.robot_id}_{stamp}.mcap", "xb"
        first = Path(self.files[0])
        return first.with_name(f"{first.stem}.{index:03d}.mcap"), "xb"

    def _open_next(self) -> None:
        config = self._config
        path, mode = self._next_path()
        stream = path.open(mode)
        writer = Writer(stream, chunk_size=config.chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"gaitd {config.software_version}")
        self._channels = {}
        for topic, schema in CHANNELS.items():
            schema_id = writer.register_schema(schema["title"], "jsonschema",
                                               schema_bytes(schema))
            self._channels[topic] = writer.register_channel(topic, "json", schema_id)
        writer.add_metadata(METADATA_NAME, {
            "robot_id": config.layout.robot_id,
            "software_version": config.software_version,
            "start_time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(config.start_ns / 1e9))
            + f".{config.start_ns % 1_000_000_000:09d}Z",
            "start_time_ns": str(config.start_ns),
            "joint_names": json.dumps(config.layout.joint_names),
            "leg_names": json.dumps(config.layout.leg_names),
            "file_index": str(len(self.files)),
            "previous_file": Path(self.files[-1]).name if self.files else "",
        })
        writer.add_attachment(config.start_ns, time.time_ns(), DESCRIPTION_ATTACHMENT,
                              "application/toml", config.description_toml.encode())
        stream.flush()
        self._stream, self._writer = stream, writer
        self.files.append(str(path))
        self._file_first_ns = None
        self._last_fsync = time.monotonic()
