"""The recorder process: frames from the loop's pipe in, MCAP files out (issue 7).

Started by :meth:`firmware_host.recording.recorder.Recorder.start` with the ``spawn``
method (the service holds Zenoh's Rust threads; forking it is unsafe, docs/ref/runtime.md §1.3).
It owns all the slow work the control loop must never wait on: JSON encoding, ZSTD
chunk compression, file writes, fsync, rotation.

It runs at normal priority even when spawned by a SCHED_FIFO thread (the loop must
keep the real-time priority to itself, docs/ref/runtime.md §4). It ends when the pipe reaches end
of file (the loop closed the recording, or the control process died), or on SIGTERM;
both finish the file properly. SIGINT is ignored: Ctrl-C
reaches the whole process group, and the service decides when recording ends. SIGXFSZ is
ignored so that a file-size limit fails the write (``EFBIG``) instead of killing the
process. A write error (disk full, unwritable directory) is reported to the loop side and
ends the process: the loop then sees a broken pipe and counts every later record.

Reports sent back: ``{"ready": path}`` once the first file is open, then, at the end, one
dict with ``error`` (``None`` or text), ``recorded`` (records taken into files),
``ticks``, ``files`` and ``counts`` (messages per channel). A failure to open the first
file sends only the second.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time
from multiprocessing.connection import Connection
from types import FrameType
from typing import Any

from firmware_host.description.kinematics import Chain, build_chain
from firmware_host.description.load import parse_description
from firmware_host.description.reader import ConfigError
from firmware_host.recording.messages import (
    DrawnAngles,
    frame_transform,
    joint_transforms,
    log_message,
    log_time_ns,
    tick_message,
)
from firmware_host.recording.records import FRAME, LOG_LEVELS, Kind, TickCodec, TickSample
from firmware_host.recording.sink import McapSink, SinkConfig

_NAME = "gaitd.recorder"
_READ_SIZE = 1 << 16
POLL_INTERVAL_S = 0.01
TF_PERIOD_NS = 20_000_000
"""``/tf`` is written at most every 20 ms (50 Hz, plenty for Foxglove's 3D view; half the
recorder's work at 500 Hz). ``/tick`` keeps the attitude of every tick, exact. ``/tf``
carries the tick's pose when it has one (``gaitd sim``: the world's ground truth),
otherwise the attitude with zero translation (a robot has no pose source). At the same
rate ``/tf`` carries a frame per joint, each link of the robot's URDF in its parent at
the last measured angle (:func:`~firmware_host.recording.messages.joint_transforms`), so
Foxglove's 3D panel moves the legs in a recording as in the live view."""


class FrameWriter:
    """Turns frames into messages on a :class:`McapSink` and counts what it took."""

    def __init__(self, sink: McapSink, config: SinkConfig) -> None:
        self.sink = sink
        self.config = config
        self.codec = TickCodec(config.layout)
        self.mode, self.gait = "", ""
        self.command: dict[str, Any] = {}
        self.recorded = 0
        self.ticks = 0
        self.dropped_seen = 0
        self.last_ns = config.start_ns
        self.next_tf_ns = 0
        self.next_joints_ns = 0
        self.chain = _chain(config)
        self.angles = DrawnAngles(len(config.layout.joint_names))
        self.ended = False

    def log(self, level: str, text: str) -> None:
        self.sink.write("/log", self.last_ns, log_message(self.last_ns, LOG_LEVELS[level], _NAME,
                                                          text))

    def frame(self, kind: int, payload: bytes) -> None:
        start = self.config.start_ns
        if kind == Kind.TICK:
            sample = self.codec.unpack(payload)
            ns = self.last_ns = log_time_ns(start, sample.t)
            if sample.dropped > self.dropped_seen:
                self.log("warning", f"the loop could not hand over "
                         f"{sample.dropped - self.dropped_seen} records before tick "
                         f"{sample.tick} (recorder behind); {sample.dropped} so far")
                self.dropped_seen = sample.dropped
            self.sink.write("/tick", ns, tick_message(sample, self.config.layout, self.mode,
                                                      self.gait, self.command))
            placed = sample.pose is not None or sample.attitude is not None
            if placed and ns >= self.next_tf_ns:
                self.sink.write("/tf", ns, _transform(ns, sample))
                self.next_tf_ns = ns + TF_PERIOD_NS
            if self.chain is not None and ns >= self.next_joints_ns:
                angles = self.angles.update(sample.measured, sample.target)
                for message in joint_transforms(ns, self.chain, angles):
                    self.sink.write("/tf", ns, message)
                self.next_joints_ns = ns + TF_PERIOD_NS
            self.ticks += 1
            self.recorded += 1
            return
        body: dict[str, Any] = json.loads(payload)
        if kind == Kind.STATE:
            self.mode, self.gait, self.command = body["mode"], body["gait"], body["command"]
            return
        if kind == Kind.END:
            self.ended = True
            dropped = body["dropped"]
            level = "warning" if dropped else "info"
            self.log(level, f"recording closed: {body['sent']} records handed over, "
                     f"{dropped} could not be taken")
            return
        ns = self.last_ns = log_time_ns(start, body["t"])
        if kind == Kind.COMMAND:
            self.sink.write("/command", ns, body)
        elif kind == Kind.STATUS:
            self.sink.write("/status", ns, body)
        elif kind == Kind.LOG:
            self.sink.write("/log", ns, log_message(ns, body["level"], body["name"],
                                                    body["message"]))
        else:
            raise ValueError(f"corrupt record stream: unknown frame kind {kind}")
        self.recorded += 1


def _chain(config: SinkConfig) -> Chain | None:
    """The link tree of the recorded robot, or None if the recording has no description
    of the layout's joints (then ``/tf`` has no joint frames)."""
    try:
        chain = build_chain(parse_description(config.description_toml))
    except (ConfigError, ValueError):
        return None
    return chain if chain.joint_names == config.layout.joint_names else None


def _transform(ns: int, sample: TickSample) -> dict[str, Any]:
    """``/tf``: the body's pose in the world if the tick has one (a simulation's ground
    truth), else its attitude alone (a robot)."""
    if sample.pose is not None:
        x, y, z, roll, pitch, yaw = sample.pose
        return frame_transform(ns, (roll, pitch, yaw), (x, y, z))
    assert sample.attitude is not None
    return frame_transform(ns, sample.attitude)


class _Termination:
    """Set by SIGTERM; the pump looks at it every :data:`POLL_INTERVAL_S`.
    (Raising from the handler could tear a message half-way into a chunk.)"""

    requested = False

    @classmethod
    def request(cls, signum: int, frame: FrameType | None) -> None:
        cls.requested = True


def _pump(fd: int, feed: FrameWriter) -> None:
    """Read frames until end of file, END or SIGTERM, keeping chunks flushed on time.

    The pipe is polled every :data:`POLL_INTERVAL_S` rather than waited on: a reader
    asleep on the pipe must be woken by each write, which costs the control loop tens of
    µs per tick on a loaded VM; a reader that is not waiting costs it nothing."""
    os.set_blocking(fd, False)
    buffer = bytearray()
    header = FRAME.size
    while not (feed.ended or _Termination.requested):
        time.sleep(POLL_INTERVAL_S)
        while True:
            try:
                data = os.read(fd, _READ_SIZE)
            except BlockingIOError:
                break
            if not data:
                return
            buffer += data
            pos, end = 0, len(buffer)
            while end - pos >= header:
                length, kind = FRAME.unpack_from(buffer, pos)
                if end - pos - header < length:
                    break
                feed.frame(kind, bytes(buffer[pos + header:pos + header + length]))
                pos += header + length
            del buffer[:pos]
        feed.sink.service()


def run(reader: Connection, report: Connection, config: SinkConfig) -> None:
    """Process entry point: record until the loop closes the pipe, then report."""
    if os.sched_getscheduler(0) != os.SCHED_OTHER:  # inherited from a real-time parent
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _Termination.request)
    result: dict[str, Any] = {"error": None, "recorded": 0, "ticks": 0, "files": [],
                              "counts": {}}
    sink: McapSink | None = None
    feed: FrameWriter | None = None
    try:
        sink = McapSink(config)
        with contextlib.suppress(BrokenPipeError):  # the loop side is gone: record anyway
            report.send({"ready": sink.files[0]})
        feed = FrameWriter(sink, config)
        feed.log("info", f"recording robot {config.layout.robot_id} with gaitd "
                 f"{config.software_version}")
        _pump(reader.fileno(), feed)
        sink.close()
    except OSError as err:
        where = sink.files[-1] if sink is not None and sink.files else config.target
        result["error"] = f"recording stopped, cannot write {where}: {err}"
        if sink is not None:
            sink.abandon()
    except Exception as err:  # a bug must still reach the loop side as a report
        result["error"] = f"recording stopped: recorder failed: {err!r}"
        if sink is not None:
            sink.abandon()
    finally:
        reader.close()
    if sink is not None:
        result.update(files=sink.files, counts=sink.counts)
    if feed is not None:
        result.update(recorded=feed.recorded, ticks=feed.ticks)
    with contextlib.suppress(BrokenPipeError):
        report.send(result)
    report.close()
