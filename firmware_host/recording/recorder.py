"""The control loop's side of recording (issue 7; docs/design.md §2 step 6, §5 "MCAP").

::

    layout = RecordLayout(robot_id, joint_names, leg_names)        # fixed for a run
    rec = Recorder.start(directory_or_path, layout, description_toml, software_version)
    rec.tick(tick, t, dt=..., ...)  # once per control tick; False = dropped (counted)
    rec.command(t, verb, args, reply); rec.status(t, status); rec.log(t, level, name, text)
    rec.dropped; rec.error   # counters and the recorder's error for telemetry
    summary = rec.close()    # finishes the files; idempotent

The loop never waits on the recorder: every record is one non-blocking ``write`` of a
compact frame (``records.py``) to a pipe of :data:`PIPE_BYTES`, read by a separate process
(``recorder_process.py``, started with ``spawn``: docs/ref/runtime.md §1.3 and §4.2 — a writer in
the control process stalls it for milliseconds at each chunk close). A record the pipe
cannot take (recorder behind, or gone after a disk error) is dropped and counted: the
count rides in the next tick record, so the file's ``/log`` says where records are
missing, and the summary gives the totals. Only the two ends block, before and after
the loop: :meth:`Recorder.start` until the recorder has its first file open (at most
:data:`READY_TIMEOUT_S`), :meth:`Recorder.close` for at most its ``timeout``.
"""

from __future__ import annotations

import array
import contextlib
import fcntl
import multiprocessing
import os
import select
import termios
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy.typing as npt

from firmware_host.childproc import start_detached
from firmware_host.recording import recorder_process
from firmware_host.recording.records import Kind, RecordLayout, TickCodec, json_frame, log_level
from firmware_host.recording.sink import SinkConfig

PIPE_BYTES = 1 << 20
"""Pipe capacity asked of the kernel: about 1800 hexapod ticks, 3.6 s at 500 Hz."""
READY_TIMEOUT_S = 10.0
"""How long :meth:`Recorder.start` waits for the recorder to open its first file (a
fresh interpreter takes about a second on a loaded 2-core machine)."""


@dataclass(frozen=True)
class RecordingSummary:
    """What became of a recording. Records are ticks, commands, status and log messages.

    ``sent``: handed to the recorder; ``dropped``: the loop could not hand over (pipe
    full, or the recorder had stopped); ``recorded``: taken into the files by the
    recorder; ``lost``: handed over but never recorded (the recorder stopped on an error
    or was killed); ``counts``: MCAP messages per channel, the recorder's own included.
    """

    files: tuple[str, ...]
    sent: int
    dropped: int
    recorded: int
    ticks_sent: int
    ticks_recorded: int
    error: str | None
    counts: Mapping[str, int] = field(default_factory=dict)

    @property
    def lost(self) -> int:
        return self.sent - self.recorded


class Recorder:
    """Feeds one recording; made by :meth:`start`, one per run of the loop."""

    def __init__(self, process: Any, pipe: Connection, report: Connection,
                 codec: TickCodec) -> None:
        self._process = process
        self._pid: int = process.pid
        self._pipe = pipe
        self._fd = pipe.fileno()
        self._report: Connection | None = report
        self._codec = codec
        self._pending: memoryview | None = None
        self._broken = False
        self._closed = False
        self._mode: object = None
        self._gait: object = None
        self._command: dict[str, object] | None = None
        self._sent = 0
        self._ticks_sent = 0
        self._dropped = 0
        self._result: dict[str, Any] | None = None
        self._files: list[str] = []
        self._error: str | None = None
        self._summary: RecordingSummary | None = None

    @classmethod
    def start(cls, directory_or_path: str | os.PathLike[str], layout: RecordLayout,
              description_toml: str, software_version: str, *,
              rotate_bytes: int = 256 << 20, rotate_seconds: float = 1800.0,
              chunk_size: int = 64 << 10) -> Recorder:
        """Spawn the recorder process and return once it has opened its first file, or
        failed to (then :attr:`error` says why and every record is dropped and counted;
        nothing is raised, the robot can walk without a recording). A recorder that is
        not up after :data:`READY_TIMEOUT_S` keeps starting while the loop runs (the pipe
        holds its records meanwhile). ``directory_or_path``: a ``.mcap`` file, or a directory for
        files named ``<robot>_<UTC start>.mcap``; a new file is begun after
        ``rotate_bytes`` bytes or ``rotate_seconds`` seconds; ``chunk_size`` [bytes]
        caps an MCAP chunk (a chunk also closes 25 ms after it opened). Loop time 0
        (``t`` of the records) is taken to be now."""
        if not isinstance(layout, RecordLayout):
            raise TypeError(f"layout must be a RecordLayout, got {type(layout).__name__}")
        for name, value in (("rotate_bytes", rotate_bytes), ("rotate_seconds", rotate_seconds),
                            ("chunk_size", chunk_size)):
            if not value > 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not isinstance(description_toml, str) or not isinstance(software_version, str):
            raise TypeError("description_toml and software_version must be strings")
        config = SinkConfig(
            target=str(Path(directory_or_path)), layout=layout,
            description_toml=description_toml, software_version=software_version,
            start_ns=time.time_ns(), rotate_bytes=int(rotate_bytes),
            rotate_seconds=float(rotate_seconds), chunk_size=int(chunk_size),
        )
        pipe_out, pipe_in = multiprocessing.Pipe(duplex=False)
        report_out, report_in = multiprocessing.Pipe(duplex=False)
        try:  # out of the terminal's reach: the service says when recording ends
            process = start_detached(recorder_process.run, (pipe_out, report_in, config),
                                     name=f"gaitd-recorder-{layout.robot_id}")
        finally:
            pipe_out.close()
            report_in.close()
        os.set_blocking(pipe_in.fileno(), False)
        with contextlib.suppress(OSError):  # unprivileged and above pipe-max-size: default
            fcntl.fcntl(pipe_in.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        recorder = cls(process, pipe_in, report_out, TickCodec(layout))
        recorder._collect(READY_TIMEOUT_S)
        return recorder

    # -- the loop side: never blocks -------------------------------------------------

    def tick(self, tick: int, t: float, *, dt: float, lateness_us: float, mode: str, gait: str,
             target: npt.ArrayLike, measured: npt.ArrayLike, phase: npt.ArrayLike,
             amplitude: npt.ArrayLike, offset: npt.ArrayLike, feed: npt.ArrayLike,
             support: npt.ArrayLike, duty: float,
             attitude: tuple[float, float, float] | None,
             stale: bool, command: Mapping[str, object],
             pose: tuple[float, float, float, float, float, float] | None = None) -> bool:
        """Record one control tick (the ``/tick`` fields of docs/design.md §6). ``t``, ``dt`` [s];
        ``lateness_us`` [µs]; ``target``/``measured`` [rad], J values in layout order
        (NaN = not measured); ``phase`` [rad], ``amplitude``, ``offset``, ``feed`` and
        ``support`` (bool), L values; ``duty`` the duty factor β (Eq. 4); ``attitude``
        (roll, pitch, yaw) [rad] or ``None``;
        ``pose`` the body in the world (x, y, z [m], roll, pitch, yaw [rad]) if a pose
        source knows it (``/tf``), else ``None``.
        Returns False when the record was dropped (counted in :attr:`dropped`). All but
        ``tick`` and ``t`` are keyword-only: seventeen values in a row are easy to swap."""
        self._check_open()
        frame = self._codec.pack(tick, t, dt, lateness_us, self._dropped, attitude, stale,
                                 target, measured, phase, amplitude, offset, feed, support,
                                 duty, pose)
        if mode != self._mode or gait != self._gait or command != self._command:
            if not isinstance(command, Mapping):
                raise TypeError(f"command must be a mapping, got {type(command).__name__}")
            state = json_frame(Kind.STATE, {"mode": mode, "gait": gait, "command": command})
            if not self._send(state):
                return self._drop()
            self._mode, self._gait, self._command = mode, gait, dict(command)
        if not self._send(frame):
            return self._drop()
        self._sent += 1
        self._ticks_sent += 1
        return True

    def command(self, t: float, verb: str, args: Mapping[str, object],
                reply: Mapping[str, object]) -> bool:
        """Record an operator command and the reply it got (``reply["ok"]`` a bool)."""
        self._check_open()
        if not isinstance(verb, str) or not isinstance(args, Mapping):
            raise TypeError("verb must be a string and args a mapping")
        if not isinstance(reply, Mapping) or not isinstance(reply.get("ok"), bool):
            raise ValueError(f"reply must be a mapping with a bool 'ok', got {reply!r}")
        return self._record(json_frame(Kind.COMMAND, {"t": float(t), "verb": verb,
                                                      "args": args, "reply": reply}))

    def status(self, t: float, status: Mapping[str, object]) -> bool:
        """Record the service status (the Zenoh ``status`` payload) at ``t`` [s]."""
        self._check_open()
        if not isinstance(status, Mapping):
            raise TypeError(f"status must be a mapping, got {type(status).__name__}")
        return self._record(json_frame(Kind.STATUS, {"t": float(t), "status": status}))

    def log(self, t: float, level: int | str, name: str, message: str) -> bool:
        """Record a ``foxglove.Log`` message; ``level`` 0–5 or a name (``"error"``)."""
        self._check_open()
        number = log_level(level)
        if not isinstance(name, str) or not isinstance(message, str):
            raise TypeError("name and message must be strings")
        return self._record(json_frame(Kind.LOG, {"t": float(t), "level": number,
                                                  "name": name, "message": message}))

    @property
    def dropped(self) -> int:
        """Records the loop could not hand over so far."""
        return self._dropped

    @property
    def error(self) -> str | None:
        """Why the recorder stopped (disk full, unwritable directory, died), or None."""
        self._collect(0.0)
        return self._error

    @property
    def backlog(self) -> int:
        """Bytes handed over that the recorder has not read yet (0 once it is gone)."""
        if self._broken or self._closed:
            return 0
        buffer = array.array("i", [0])
        fcntl.ioctl(self._fd, termios.FIONREAD, buffer)
        return buffer[0]

    @property
    def pid(self) -> int:
        """Process id of the recorder process."""
        return self._pid

    # -- closing ---------------------------------------------------------------------

    def close(self, timeout: float = 5.0) -> RecordingSummary:
        """Let the recorder finish its files and exit; wait at most ``timeout`` [s]
        (then it is stopped, and its last file is left for ``gaitd log recover``)."""
        if self._summary is not None:
            return self._summary
        self._closed = True
        deadline = time.monotonic() + timeout
        end = json_frame(Kind.END, {"sent": self._sent, "dropped": self._dropped})
        if not self._broken:
            self._write_until(bytes(self._pending or b"") + end, deadline)
        self._pipe.close()
        self._collect(max(0.0, deadline - time.monotonic()))
        self._process.join(max(0.0, deadline - time.monotonic()))
        self._collect(0.0)
        late = self._process.is_alive()
        if late:
            self._process.terminate()  # SIGTERM: it finishes the file it has
            self._process.join(1.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join()
        self._collect(0.0)
        if late:
            self._error = self._error or f"the recorder did not finish within {timeout} s"
        if self._report is not None:
            self._report.close()
            self._report = None
        self._process.close()
        result = self._result or {}
        self._summary = RecordingSummary(
            files=tuple(result.get("files", self._files)), sent=self._sent, dropped=self._dropped,
            recorded=result.get("recorded", 0), ticks_sent=self._ticks_sent,
            ticks_recorded=result.get("ticks", 0), error=self._error,
            counts=result.get("counts", {}),
        )
        return self._summary

    # -- internals -------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the recorder is closed")

    def _record(self, frame: bytes) -> bool:
        if self._send(frame):
            self._sent += 1
            return True
        return self._drop()

    def _drop(self) -> bool:
        self._dropped += 1
        return False

    def _send(self, frame: bytes) -> bool:
        """One non-blocking write; a frame larger than the pipe's atomic size may go out
        in parts, and then nothing else is sent until its rest is out."""
        if self._broken:
            return False
        try:
            if self._pending is not None:
                written = os.write(self._fd, self._pending)
                self._pending = self._pending[written:] or None
                if self._pending is not None:
                    return False
            written = os.write(self._fd, frame)
        except BlockingIOError:
            return False
        except BrokenPipeError:
            self._broken = True
            return False
        if written < len(frame):
            self._pending = memoryview(frame)[written:]
        return True

    def _write_until(self, data: bytes, deadline: float) -> None:
        view = memoryview(data)
        while view and not self._broken:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([], [self._fd], [], remaining)[1]:
                return
            try:
                view = view[os.write(self._fd, view):]
            except BlockingIOError:
                continue
            except BrokenPipeError:
                self._broken = True
        self._pending = None

    def _collect(self, timeout: float) -> None:
        """Take the recorder's reports that have arrived (waiting up to ``timeout`` [s]
        for the next one), or note that it died without its final report."""
        while self._report is not None and self._result is None:
            try:
                if not self._report.poll(timeout):
                    return
                message = self._report.recv()
            except EOFError:
                code = self._process.exitcode
                self._error = "the recorder process died without a report" + (
                    f" (exit code {code})" if code is not None else "")
                self._result = {}
                return
            timeout = 0.0  # one report waited for; take the others that are there
            if "ready" in message:
                self._files.append(message["ready"])
                continue
            self._result = message
            self._error = message["error"]
