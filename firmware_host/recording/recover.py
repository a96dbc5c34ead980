"""Rebuild a valid MCAP file from a torn one (issue 7; docs/ref/runtime.md §2.3).

A crash or power loss leaves a file without its summary and footer, often cut in the
middle of a record. :func:`recover` scans the file record by record from the start and
rewrites everything readable into a new file with a fresh summary: schemas, channels,
messages (inside and outside chunks), metadata and attachments. A chunk cut short by
the tear is decompressed as far as it goes, and its complete messages are kept; a chunk
failing its CRC is dropped whole (none of its messages can be trusted).
This is what the official ``mcap recover`` does, without its binary (not on PyPI).

:func:`recover_torn_files` does it in place for every torn file of a directory; the
service runs it on its recording directory at start.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from firmware_host.recording.reader import RecordingError

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, crc


@dataclass
class RecoveryReport:
    """What :func:`recover` kept. ``complete``: the source was read to its end without
    damage (nothing was lost); ``tail_bytes``: bytes at the end that were unreadable;
    ``error``: why nothing could be kept (set by :func:`recover_torn_files` only)."""

    source: str
    output: str
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    chunks: int = 0
    damaged_chunks: int = 0
    metadata: int = 0
    attachments: int = 0
    tail_bytes: int = 0
    complete: bool = False
    error: str | None = None


def _split(data: bytes) -> Iterator[tuple[int, bytes]]:
    """The complete records (opcode, body) at the start of ``data``."""
    pos = 0
    while len(data) - pos >= _RECORD.size:
        opcode, length = _RECORD.unpack_from(data, pos)
        body = data[pos + _RECORD.size: pos + _RECORD.size + length]
        if len(body) < length:
            return
        yield opcode, body
        pos += _RECORD.size + length


def _chunk_content(body: bytes) -> bytes | None:
    """Uncompressed records of a whole chunk record, or None when the chunk fails its
    size or CRC check (then no message of it can be trusted)."""
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        if chunk.compression == "zstd":
            data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
        elif chunk.compression == "":
            data = chunk.data
        else:
            return None
    except (struct.error, zstandard.ZstdError, ValueError, McapError):
        return None
    if len(data) != chunk.uncompressed_size or chunk.uncompressed_crc not in (
            0, zlib.crc32(data)):
        return None
    return data


def _partial_chunk(body: bytes) -> bytes:
    """The records that decompress from a chunk record cut short by a tear: ZSTD gives
    every complete block (128 KiB) before the cut; an uncompressed chunk gives all."""
    try:
        pos = _CHUNK_HEAD.size
        (name_length,) = struct.unpack_from("<I", body, pos)
        compression = body[pos + 4: pos + 4 + name_length].decode()
        payload = body[pos + 4 + name_length + 8:]
        if compression == "":
            return payload
        if compression == "zstd":
            out = io.BytesIO()
            with contextlib.suppress(zstandard.ZstdError):
                out.write(zstandard.ZstdDecompressor().decompressobj().decompress(payload))
            return out.getvalue()
    except (struct.error, UnicodeDecodeError):
        pass
    return b""


class _Rewriter:
    """Feeds the records of a source into a new :class:`Writer`, renumbering ids."""

    def __init__(self, writer: Writer, report: RecoveryReport) -> None:
        self.writer = writer
        self.report = report
        self.schemas: dict[int, int] = {0: 0}
        self.channels: dict[int, tuple[int, str]] = {}

    def record(self, opcode: int, body: bytes, whole: bool = True) -> None:
        """Rewrite one record; ``whole`` False for a chunk cut short by the tear."""
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.SCHEMA:
            schema = Schema.read(stream)
            if schema.id not in self.schemas:
                self.schemas[schema.id] = self.writer.register_schema(
                    schema.name, schema.encoding, schema.data)
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(stream)
            if channel.id not in self.channels and channel.schema_id in self.schemas:
                new_id = self.writer.register_channel(
                    channel.topic, channel.message_encoding, self.schemas[channel.schema_id],
                    channel.metadata)
                self.channels[channel.id] = (new_id, channel.topic)
        elif opcode == Opcode.MESSAGE:
            message = Message.read(stream, len(body))
            if message.channel_id in self.channels:
                new_id, topic = self.channels[message.channel_id]
                self.writer.add_message(new_id, message.log_time, message.data,
                                        message.publish_time, message.sequence)
                self.report.messages += 1
                self.report.topics[topic] = self.report.topics.get(topic, 0) + 1
        elif opcode == Opcode.CHUNK:
            content = _chunk_content(body) if whole else _partial_chunk(body)
            self.report.chunks += 1
            self.report.damaged_chunks += content is None or not whole
            for inner in _split(content or b""):
                self.record(*inner)
        elif opcode == Opcode.METADATA:
            metadata = Metadata.read(stream)
            self.writer.add_metadata(metadata.name, metadata.metadata)
            self.report.metadata += 1
        elif opcode == Opcode.ATTACHMENT:
            attachment = Attachment.read(stream)
            self.writer.add_attachment(attachment.create_time, attachment.log_time,
                                       attachment.name, attachment.media_type, attachment.data)
            self.report.attachments += 1


def _scan(source: BinaryIO, size: int) -> Iterator[tuple[int, bytes, bool]]:
    """Records of the data section in file order, up to the summary or the tear, as
    (opcode, body, whole); only the last one can be cut short (``whole`` False)."""
    pos = len(MAGIC)
    while True:
        head = source.read(_RECORD.size)
        if len(head) < _RECORD.size:
            return
        opcode, length = _RECORD.unpack(head)
        body = source.read(min(length, size - pos - _RECORD.size))
        pos += _RECORD.size + len(body)
        yield opcode, body, len(body) == length
        if len(body) < length or opcode == Opcode.DATA_END:
            return


def recover(source: str | Path, output: str | Path) -> RecoveryReport:
    """Rewrite every readable record of ``source`` into a new, complete ``output``."""
    report = RecoveryReport(str(source), str(output))
    try:
        with Path(source).open("rb") as src:
            if src.read(len(MAGIC)) != MAGIC:
                raise RecordingError(f"{source}: not an MCAP file (no MCAP magic at the start)")
            with Path(output).open("wb") as out:
                _rewrite(src, os.fstat(src.fileno()).st_size, out, report)
    except OSError as err:
        raise RecordingError(f"cannot recover {source} into {output}: {err}") from err
    return report


def _rewrite(src: BinaryIO, size: int, out: BinaryIO, report: RecoveryReport) -> None:
    records = _scan(src, size)
    first = next(records, None)
    profile = ""
    if first is not None and first[0] == Opcode.HEADER and first[2]:
        profile = Header.read(ReadDataStream(io.BytesIO(first[1]))).profile
    consumed = len(MAGIC)
    writer = Writer(out, chunk_size=1 << 20, compression=CompressionType.ZSTD)
    writer.start(profile=profile, library="gaitd log recover")
    rewriter = _Rewriter(writer, report)
    for opcode, body, whole in itertools.chain([first] if first else [], records):
        if opcode == Opcode.DATA_END:
            report.complete = report.damaged_chunks == 0
            break
        if not whole and opcode != Opcode.CHUNK:
            break  # a message or metadata cut short has nothing worth keeping
        try:
            rewriter.record(opcode, body, whole)
        except (struct.error, McapError, UnicodeDecodeError, ValueError):
            report.damaged_chunks += opcode == Opcode.CHUNK
            break
        if whole:
            consumed += _RECORD.size + len(body)
    writer.finish()
    report.tail_bytes = 0 if report.complete else size - consumed


def is_torn(path: str | Path) -> bool:
    """True if ``path`` does not end with the MCAP magic (no footer: never finished)."""
    with Path(path).open("rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        if size < 2 * len(MAGIC):
            return True
        stream.seek(size - len(MAGIC))
        return stream.read() != MAGIC


def recover_torn_files(directory: str | Path) -> list[RecoveryReport]:
    """Recover, in place, every torn ``*.mcap`` file in ``directory``. A file with
    nothing readable is renamed ``*.mcap.unreadable`` so that it is not tried again."""
    reports = []
    for path in sorted(Path(directory).glob("*.mcap")):
        if not is_torn(path):
            continue
        temporary = path.with_name(path.name + ".recovering")
        try:
            report = recover(path, temporary)
        except RecordingError as err:
            temporary.unlink(missing_ok=True)
            unreadable = path.with_name(path.name + ".unreadable")
            path.rename(unreadable)
            reports.append(RecoveryReport(str(path), str(unreadable), error=str(err)))
            continue
        temporary.replace(path)
        report.output = str(path)
        reports.append(report)
    return reports
