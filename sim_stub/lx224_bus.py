"""A bus of simulated LX-224HV servos behind a pseudo-terminal.

The real driver opens :attr:`SimServoBus.port` (a ``/dev/pts/N`` path) with pyserial and
talks to the servos byte for byte (docs/ref/lx224hv.md §1–§2, ``sim_stub.lx224_servo``).

Half-duplex wire timing at the baud rate (8N1, 10 bits per byte, docs/ref/lx224hv.md §5): host bytes
occupy the wire back to back from the moment they are read from the pty; a servo answers
a request ``latency_s`` (plus one bit time per slot position modulo 8, so two servos never
answer in perfect step) after the request's last byte, and the host receives the reply
when its last byte has left the wire. A host byte on the wire while a reply is on it is a
**collision** (:attr:`collisions`): it garbles the reply (wired-AND) and what the servos
hear. Two servos answering at once (a duplicate ID) clash bit by bit on the wire; the host
receives the wired-AND of their UART bit streams (:attr:`reply_clashes`).

Also modelled: a host at the wrong baud rate (servos hear nothing), an adapter that echoes
the host's bytes, fault injection (:mod:`sim_stub.lx224_faults`), EEPROM values persisted
to a JSON file so separate tool invocations see one set of servos.

Not modelled: electrical levels, noise other than injected stray bytes, servos hearing
each other's replies, the real servos' unknown reply latency (``latency_s`` is a guess),
mechanics (an unloaded servo stays where it is; no load, no stall, no heating), LED light.
Servos hear host bytes garbled only by replies already on the wire when the bytes arrive.

Free of globals: several buses, and buses in other processes, run side by side.
"""

from __future__ import annotations

import contextlib
import ctypes
import heapq
import json
import os
import random
import select
import termios
import threading
import time
import tty
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from drivers.lx224.protocol import CENTER_UNITS, Message, answers, decode_request, encode_reply
from drivers.lx224.wire import BROADCAST_ID, parse_frames
from sim_stub.lx224_faults import (
    Absent,
    BadChecksum,
    DelayReplies,
    DropReplies,
    Echo,
    Fault,
    Silent,
    StrayBytes,
)
from sim_stub.lx224_servo import Eeprom, ServoFaults, SimServo

BITS_PER_BYTE = 10
_PR_SET_TIMERSLACK = 29  # linux/prctl.h


@dataclass
class _Reply:
    start: float
    end: float
    data: bytearray
    collided: bool = False


def wired_and(streams: list[tuple[float, bytes]], bit_time: float) -> tuple[float, bytes]:
    """What a UART receives when several transmitters drive one open-drain line at once.

    ``streams`` are (start time [s], bytes) sent 8N1; the line is low when any transmitter
    sends a 0. Returns (start of the first stream, decoded bytes); a byte whose stop bit
    reads low (framing error) arrives as 0x00, as Linux's tty layer delivers it in raw mode.
    """
    first = min(start for start, _ in streams)
    bits: list[int] = []
    for start, data in streams:
        offset = round((start - first) / bit_time)
        frame_bits = [1] * offset
        for byte in data:
            frame_bits += [0, *((byte >> k) & 1 for k in range(8)), 1]
        width = max(len(bits), len(frame_bits))
        bits += [1] * (width - len(bits))
        frame_bits += [1] * (width - len(frame_bits))
        bits = [a & b for a, b in zip(bits, frame_bits, strict=True)]
    out = bytearray()
    i = 0
    while i + BITS_PER_BYTE <= len(bits):
        if bits[i]:
            i += 1
            continue
        value = sum(bits[i + 1 + k] << k for k in range(8))
        out.append(value if bits[i + 9] else 0)
        i += BITS_PER_BYTE
    return first, bytes(out)


class SimServoBus:
    """N simulated LX-224HV servos on one half-duplex bus, served by a thread over a pty.

    ``ids`` are the servo IDs at first power-up (one servo per entry; repeat an ID to
    simulate a duplicate). With ``eeprom_path`` the saved values (IDs included) are loaded
    from and written to that JSON file. Times are on ``clock`` (CLOCK_MONOTONIC seconds).
    """

    def __init__(
        self,
        ids: Iterable[int] = range(1, 19),
        *,
        baud: int = 115200,
        eeprom_path: str | Path | None = None,
        latency_s: float = 100e-6,
        echo: bool = False,
        positions: Iterable[float] | None = None,
        seed: int = 0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        id_list = list(ids)
        if not id_list:
            raise ValueError("a simulated bus needs at least one servo")
        if any(not 0 <= i <= 253 for i in id_list):
            raise ValueError(f"servo IDs must be 0..253: {id_list}")
        start_positions = (
            list(positions) if positions is not None else [CENTER_UNITS] * len(id_list)
        )
        if len(start_positions) != len(id_list):
            raise ValueError(f"{len(start_positions)} positions for {len(id_list)} servos")
        self._eeprom_path = Path(eeprom_path) if eeprom_path is not None else None
        eeproms = self._load_eeproms(id_list)
        self.baud = baud
        self.latency_s = latency_s
        self.echo = echo
        self._byte_time = BITS_PER_BYTE / baud
        self._termios_speed = getattr(termios, f"B{baud}", None)
        self._clock = clock
        self._rng = random.Random(seed)
        self._servos = tuple(
            SimServo(e, clock, position_units=p)
            for e, p in zip(eeproms, start_positions, strict=True)
        )
        self.collisions = 0
        self.reply_clashes = 0
        self.frames_heard = 0
        self.replies_sent = 0
        self._host_free_at = -1.0
        self._rx = bytearray()
        self._rx_times: list[float] = []
        self._replies: list[_Reply] = []
        self._deliveries: list[tuple[float, int, bytes | _Reply]] = []
        self._seq = 0
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = False
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self._wake_r, self._wake_w = os.pipe()
        self.port = os.ttyname(self._slave)

    # -- lifecycle ---------------------------------------------------------------------

    def start(self) -> None:
        """Start serving the bus in a daemon thread."""
        if self._master < 0:
            raise RuntimeError("simulated bus is closed")
        if self._thread is not None:
            raise RuntimeError("simulated bus already started")
        self._thread = threading.Thread(
            target=self._serve, name=f"lx224-sim {self.port}", daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        """Stop the thread and release the pty; safe to call twice."""
        if self._master < 0:
            return
        self._stop = True
        if self._thread is not None:
            os.write(self._wake_w, b"x")
            self._thread.join()
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            os.close(fd)
        self._master = -1

    def __enter__(self) -> SimServoBus:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- what tests and the plant use ---------------------------------------------------

    @property
    def servos(self) -> tuple[SimServo, ...]:
        """Every servo in slot order."""
        return self._servos

    def servo(self, servo_id: int) -> SimServo:
        """The (first) servo that currently has ``servo_id``; KeyError if none has."""
        for s in self._servos:
            if s.servo_id == servo_id:
                return s
        raise KeyError(f"no simulated servo has ID {servo_id}")

    def inject(self, fault: Fault) -> None:
        """Make the bus show ``fault`` from now on (see :mod:`sim_stub.lx224_faults`)."""
        if isinstance(fault, StrayBytes):
            self._deliver_at(self._clock(), bytes(fault.data))
            return
        if isinstance(fault, Echo):
            self.echo = fault.enabled
            return
        f = self.servo(fault.servo_id).faults
        if isinstance(fault, Absent):
            f.absent = True
        elif isinstance(fault, Silent):
            f.silent = True
        elif isinstance(fault, DropReplies):
            f.drop_probability = _probability(fault.probability)
        elif isinstance(fault, DelayReplies):
            f.delay_s = max(0.0, fault.delay_s)
        elif isinstance(fault, BadChecksum):
            f.bad_checksum_probability = _probability(fault.probability)

    def clear_faults(self) -> None:
        """Remove every injected per-servo fault (echo stays as it is)."""
        for s in self._servos:
            s.faults = ServoFaults()

    # -- the serving thread ---------------------------------------------------------------

    def _serve(self) -> None:
        _tight_timers()
        while not self._stop:
            with self._lock:
                due = self._deliveries[0][0] if self._deliveries else None
            timeout = 0.5 if due is None else max(0.0, due - self._clock())
            ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            if self._wake_r in ready:
                os.read(self._wake_r, 64)
            if self._master in ready:
                try:
                    data = os.read(self._master, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:  # EIO: no process has the slave open; keep serving
                    data = b""
                    time.sleep(0.001)
                if data:
                    self._on_host_bytes(data, self._clock())
            self._deliver_due(self._clock())

    def _deliver_at(self, t: float, item: bytes | _Reply) -> None:
        with self._lock:
            self._seq += 1
            heapq.heappush(self._deliveries, (t, self._seq, item))
        if threading.current_thread() is not self._thread:
            os.write(self._wake_w, b"x")

    def _deliver_due(self, now: float) -> None:
        while True:
            with self._lock:
                if not self._deliveries or self._deliveries[0][0] > now:
                    return
                _, _, item = heapq.heappop(self._deliveries)
            data = bytes(item.data) if isinstance(item, _Reply) else item
            with contextlib.suppress(BlockingIOError, OSError):  # host not reading: bytes lost
                os.write(self._master, data)

    def _on_host_bytes(self, data: bytes, now: float) -> None:
        bt = self._byte_time
        start = max(now, self._host_free_at)
        end = start + len(data) * bt
        self._host_free_at = end
        # Host bytes only move forward in time: a reply over before this chunk can't collide.
        self._replies = [r for r in self._replies if r.end > start]
        heard = bytearray(data)
        for reply in self._replies:
            if reply.start < end and reply.end > start:
                self._collide(heard, start, reply)
        if self.echo:
            self._deliver_at(end, bytes(heard))
        if (
            self._termios_speed is not None
            and termios.tcgetattr(self._slave)[5] != self._termios_speed
        ):
            return  # host at another baud rate: the servos see only framing errors
        self._rx += heard
        self._rx_times += [start + (k + 1) * bt for k in range(len(heard))]
        result = parse_frames(self._rx)
        for frame, frame_end in zip(result.frames, result.ends, strict=True):
            self.frames_heard += 1
            msg = decode_request(frame)
            if msg is not None:
                self._dispatch(msg, self._rx_times[frame_end - 1], start, end, heard)
        del self._rx[: result.consumed]
        del self._rx_times[: result.consumed]

    def _dispatch(
        self, msg: Message, t: float, chunk_start: float, chunk_end: float, heard: bytearray
    ) -> None:
        """Let every servo addressed by ``msg`` (ending on the wire at ``t``) act on it."""
        streams: list[tuple[float, bytes]] = []
        saved = False
        broadcast = msg.servo_id == BROADCAST_ID
        for slot, servo in enumerate(self._servos):
            if not (broadcast or servo.eeprom.servo_id == msg.servo_id) or not servo.hears(
                msg.servo_id, t
            ):
                continue
            values, changed = servo.execute(msg, t)
            saved = saved or changed
            if values is None or not answers(msg.command, msg.servo_id):
                continue
            f = servo.faults
            if f.silent or self._rng.random() < f.drop_probability:
                continue
            answer = bytearray(encode_reply(servo.servo_id, msg.command, *values))
            if self._rng.random() < f.bad_checksum_probability:
                answer[-1] ^= 0x5A
            delay = self.latency_s + (slot % 8) * self._byte_time / BITS_PER_BYTE + f.delay_s
            streams.append((t + delay, bytes(answer)))
        if saved:
            self._save_eeproms()
        if not streams:
            return
        if len(streams) > 1:
            self.reply_clashes += 1
        start, data = (
            wired_and(streams, self._byte_time / BITS_PER_BYTE) if len(streams) > 1 else streams[0]
        )
        reply = _Reply(start, start + len(data) * self._byte_time, bytearray(data))
        if reply.start < chunk_end:  # the host kept sending after its request
            self._collide(heard, chunk_start, reply)
        self._replies.append(reply)
        self.replies_sent += 1
        self._deliver_at(reply.end, reply)

    def _collide(self, host: bytearray, host_start: float, reply: _Reply) -> None:
        """Host bytes and a reply on the wire at once: wired-AND the overlap, count it."""
        if not reply.collided:
            reply.collided = True
            self.collisions += 1
        for k in range(len(reply.data)):
            j = round((reply.start - host_start) / self._byte_time) + k
            if 0 <= j < len(host):
                host[j] &= reply.data[k]
                reply.data[k] = host[j]

    # -- EEPROM persistence ---------------------------------------------------------------

    def _load_eeproms(self, ids: list[int]) -> list[Eeprom]:
        path = self._eeprom_path
        if path is None or not path.exists():
            return [Eeprom(servo_id=i) for i in ids]
        try:
            records = json.loads(path.read_text())["servos"]
            eeproms = [Eeprom.from_dict(r) for r in records]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{path}: not a simulated-servo EEPROM file ({err})") from err
        if len(eeproms) != len(ids):
            raise ValueError(f"{path} holds {len(eeproms)} servos, this bus has {len(ids)}")
        return eeproms

    def _save_eeproms(self) -> None:
        if self._eeprom_path is None:
            return
        text = json.dumps({"servos": [s.eeprom.to_dict() for s in self._servos]}, indent=1)
        tmp = self._eeprom_path.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(self._eeprom_path)


def _tight_timers() -> None:
    """Ask Linux for 1 ns timer slack on this thread instead of 50 µs, so that replies are
    handed over when their last byte leaves the wire; a no-op where unsupported."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)


def _probability(p: float) -> float:
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"probability {p} outside 0..1")
    return p
