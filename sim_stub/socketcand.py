"""A small socketcand server on 127.0.0.1: simulated CAN buses for other processes.

A driver in another process reaches a simulated bus with python-can's ``socketcand``
interface (``can.Bus(interface="socketcand", host="127.0.0.1", port=..., channel=...)``);
tests must not use multicast transports (docs/ref/mit-can.md §3), and python-can's
``virtual`` interface does not cross processes.

It speaks the subset of the socketcand protocol that the python-can 4.6 client uses
(``can/interfaces/socketcand/socketcand.py``)::

    server: < hi >
    client: < open NAME >        server: < ok >      (NAME must be served, else no answer
    client: < rawmode >          server: < ok >       and the client's handshake fails)
    client: < send 123 8 1 2 3 4 5 6 7 8 >           (id: 3 hex digits standard, 8 extended)
    server: < frame 123 1700000000.123456 0102030405060708 >
    server: < error 00000040 1700000000.123456 0000000000000000 >   (error frames)

Each served bus has two kinds of node. The clients see every frame on the bus but their
own, like a socketcan socket. The bus's *device side* in this process,
:meth:`SocketcandServer.bus`, is a python-can bus: every client receives what it sends,
and it receives every client's frames. Simulated motors on a device side either run
their own thread (:meth:`SimMitMotors.start`) or, with :meth:`SocketcandServer.serve_motors`,
run in the server's thread: a client's frame is handed to them and their replies go out in
the same pass. The server is one thread for every bus and client (a selector), so a frame
costs one wake-up, not a thread hand-over per hop (docs/design.md §8).

The python-can client checks each handshake answer with one ``recv``, so after the last
``< ok >`` the server holds a client's traffic for :data:`HANDSHAKE_GRACE`.

Not implemented: BCM mode, control mode, ``echo``, filters, beacons (UDP discovery).
Malformed messages are counted in :attr:`SocketcandServer.bad_messages`: answered with
``< error … >`` during the handshake (the client then fails with that text), dropped in raw
mode (where the python-can client could not parse an error message).
"""

from __future__ import annotations

import contextlib
import math
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import TracebackType

import can

from sim_stub.mit_motor import SimMitMotors

HOST = "127.0.0.1"
HANDSHAKE_GRACE = 0.05  # [s]
MOTOR_POLL = 0.01  # [s] the longest served motors go without being advanced
_MAX_MESSAGE = 256  # longest client message accepted before the buffer is dropped
_MAX_BACKLOG = 1 << 20  # [bytes] unsent to one client before it is dropped as stuck


class DeviceBus(can.BusABC):
    """The device side of one served bus: a python-can bus in this process (thread-safe).

    ``send`` puts a frame on the bus for every client; ``recv`` returns the clients'
    frames in the order they arrived. Made by :class:`SocketcandServer`.
    """

    def __init__(self, name: str, wake: Callable[[], None]) -> None:
        self._frames: deque[can.Message] = deque()  # from clients, not yet received
        self._arrived = threading.Condition()
        self.outgoing: deque[tuple[float, can.Message]] = deque()  # (time.time(), frame) to forward
        self._wake = wake
        super().__init__(channel=name)
        self.channel_info = f"socketcand bus {name!r}, device side"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.outgoing.append((time.time(), msg))
        self._wake()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        with self._arrived:
            if not self._frames and timeout != 0:
                self._arrived.wait_for(lambda: bool(self._frames), timeout)
            return (self._frames.popleft() if self._frames else None), False

    def deliver(self, msg: can.Message) -> None:
        """A client's frame arrives (the server's thread)."""
        with self._arrived:
            self._frames.append(msg)
            self._arrived.notify()


@dataclass(eq=False)
class _Client:
    conn: socket.socket
    state: str = "open"  # open → mode → raw
    bus: str | None = None
    text: str = ""  # received, not yet a complete message
    out: bytearray = field(default_factory=bytearray)
    hold_until: float = 0.0  # [s monotonic] frames wait until the handshake has been read
    writing: bool = False  # registered for writability (its socket was full)


@dataclass
class _Served:
    device: DeviceBus
    motors: SimMitMotors | None = None
    clients: list[_Client] = field(default_factory=list)
    frames_in: bool = False  # a client's frame arrived in this pass
    advanced_at: float = -math.inf  # [s monotonic] when the motors last ran


class SocketcandServer:
    """Serve the buses ``names`` on 127.0.0.1:``port`` (0 picks a free port; see
    :attr:`port`) from one thread, between :meth:`start` and :meth:`close`."""

    def __init__(self, names: Iterable[str], port: int = 0) -> None:
        self._thread: threading.Thread | None = None
        self._wake_rx, self._wake_tx = socket.socketpair()
        self._wake_rx.setblocking(False)
        self._wake_tx.setblocking(False)
        self._buses = {name: _Served(DeviceBus(name, self._wake)) for name in names}
        if not self._buses:
            self._close_sockets()
            raise ValueError("a socketcand server needs at least one bus")
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((HOST, port))
        except OSError:
            self._close_sockets()
            raise
        self._listener.listen()
        self._listener.setblocking(False)
        self.port: int = self._listener.getsockname()[1]
        self.bad_messages = 0
        self._stop = threading.Event()
        self._handshaking: list[_Client] = []  # connected, not yet on a bus
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._listener, selectors.EVENT_READ, "accept")
        self._selector.register(self._wake_rx, selectors.EVENT_READ, "wake")

    def bus(self, name: str) -> DeviceBus:
        """The device side of bus ``name``."""
        try:
            return self._buses[name].device
        except KeyError:
            raise ValueError(f"no bus {name!r}; this server has {', '.join(self._buses)}") \
                from None

    def serve_motors(self, name: str, motors: SimMitMotors) -> None:
        """Run ``motors`` (built on :meth:`bus` ``name``) in the server's thread: they are
        advanced and answer in the pass that reads a frame, and at least every
        :data:`MOTOR_POLL`. Before :meth:`start`; the motors must not run their own thread."""
        if self._thread is not None:
            raise RuntimeError("serve_motors() before start()")
        self.bus(name)
        self._buses[name].motors = motors

    def start(self) -> None:
        """Serve from a background thread until :meth:`close`."""
        if self._thread is not None:
            raise RuntimeError("the socketcand server is already running")
        self._thread = threading.Thread(target=self._run, name="socketcand", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Disconnect every client, stop the thread, release the port and the buses."""
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        for client in self._handshaking:
            client.conn.close()
        self._handshaking.clear()
        for served in self._buses.values():
            for client in served.clients:
                client.conn.close()
            served.clients.clear()
            served.device.shutdown()
        self._selector.close()
        self._close_sockets()

    def __enter__(self) -> SocketcandServer:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- the thread ------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            for key, events in self._selector.select(self._timeout(time.monotonic())):
                if key.data == "accept":
                    self._accept()
                elif key.data == "wake":
                    self._drain_wake()
                else:
                    if events & selectors.EVENT_READ:
                        self._read(key.data)
                    if events & selectors.EVENT_WRITE:
                        self._flush(key.data, time.monotonic())
            now = time.monotonic()
            for served in self._buses.values():
                if served.motors is not None and (
                    served.frames_in or now >= min(served.advanced_at + MOTOR_POLL,
                                                   served.motors.next_due)):
                    served.motors.advance(now)
                    served.motors.serve(now)
                    served.advanced_at = now
                served.frames_in = False
                while served.device.outgoing:
                    stamp, msg = served.device.outgoing.popleft()
                    self._broadcast(served, msg, stamp, None)
                for client in served.clients:
                    if client.out:
                        self._flush(client, now)

    def _timeout(self, now: float) -> float | None:
        wake = math.inf
        for served in self._buses.values():
            if served.motors is not None:
                wake = min(wake, served.advanced_at + MOTOR_POLL, served.motors.next_due)
            wake = min([wake, *(c.hold_until for c in served.clients if c.out)])
        return None if wake == math.inf else max(0.0, wake - now)

    def _accept(self) -> None:
        try:
            conn, _ = self._listener.accept()
        except BlockingIOError:
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        client = _Client(conn)
        self._handshaking.append(client)
        self._selector.register(conn, selectors.EVENT_READ, client)
        self._answer(client, "< hi >")

    def _read(self, client: _Client) -> None:
        try:
            chunk = client.conn.recv(4096)
        except BlockingIOError:
            return
        except OSError:
            chunk = b""
        if not chunk:
            self._drop(client)
            return
        client.text += chunk.decode("ascii", errors="replace")
        messages, client.text = _split(client.text)
        for text in messages:
            self._on_message(client, text)
        if len(client.text) > _MAX_MESSAGE:
            self.bad_messages += 1
            client.text = ""

    def _on_message(self, client: _Client, text: str) -> None:
        words = text.split()
        if client.state == "raw":
            msg = _parse_send(words) if words[:1] == ["send"] else None
            if msg is None:
                self.bad_messages += 1
                return
            assert client.bus is not None
            served = self._buses[client.bus]
            served.device.deliver(msg)
            served.frames_in = True
            self._broadcast(served, msg, msg.timestamp, client)
            return
        if client.state == "open" and len(words) == 2 and words[0] == "open":
            if words[1] in self._buses:
                client.bus = words[1]
                client.state = "mode"
                self._answer(client, "< ok >")
                return
            error = f"< error unknown bus {words[1]}, this server has {', '.join(self._buses)} >"
        elif client.state == "mode" and words == ["rawmode"]:
            assert client.bus is not None
            client.state = "raw"
            self._answer(client, "< ok >")
            client.hold_until = time.monotonic() + HANDSHAKE_GRACE
            self._handshaking.remove(client)
            self._buses[client.bus].clients.append(client)
            return
        else:
            error = f"< error expected {client.state} in the handshake, got {text[:40]} >"
        # During the handshake the python-can client waits for exactly one answer, so an
        # error is answered (its handshake then fails with this text) instead of dropped.
        self.bad_messages += 1
        self._answer(client, error)

    def _answer(self, client: _Client, text: str) -> None:
        client.out += text.encode("ascii", errors="replace")
        self._flush(client, time.monotonic())

    def _broadcast(self, served: _Served, msg: can.Message, stamp: float,
                   sender: _Client | None) -> None:
        receivers = [c for c in served.clients if c is not sender]
        data = _format(msg, stamp).encode("ascii") if receivers else b""
        for client in receivers:
            client.out += data
            if len(client.out) > _MAX_BACKLOG:
                self._drop(client)

    def _flush(self, client: _Client, now: float) -> None:
        """Send what the client may have now; wait for writability if its socket is full."""
        if now < client.hold_until or client.conn.fileno() < 0:
            return
        try:
            sent = client.conn.send(client.out)
        except BlockingIOError:
            sent = 0
        except OSError:
            self._drop(client)
            return
        del client.out[:sent]
        if client.writing != bool(client.out):
            client.writing = bool(client.out)
            events = selectors.EVENT_READ | (selectors.EVENT_WRITE if client.writing else 0)
            self._selector.modify(client.conn, events, client)

    def _drop(self, client: _Client) -> None:
        if client.conn.fileno() >= 0:
            self._selector.unregister(client.conn)
            client.conn.close()
        if client in self._handshaking:
            self._handshaking.remove(client)
        for served in self._buses.values():
            if client in served.clients:
                served.clients.remove(client)

    def _wake(self) -> None:
        if threading.current_thread() is not self._thread:
            # BlockingIOError: a wake-up is already pending; OSError: the server is closed.
            with contextlib.suppress(BlockingIOError, OSError):
                self._wake_tx.send(b"\0")

    def _drain_wake(self) -> None:
        with contextlib.suppress(BlockingIOError):
            while self._wake_rx.recv(4096):
                pass

    def _close_sockets(self) -> None:
        for sock in (self._wake_rx, self._wake_tx, getattr(self, "_listener", None)):
            if sock is not None:
                sock.close()


def _split(buffer: str) -> tuple[list[str], str]:
    """Complete ``< … >`` messages (inner text) in ``buffer`` and the unparsed rest."""
    messages = []
    while (end := buffer.find(">")) != -1:
        start = buffer.find("<")
        if 0 <= start < end:
            messages.append(buffer[start + 1 : end].strip())
        buffer = buffer[end + 1 :]
    return messages, buffer


def _parse_send(words: list[str]) -> can.Message | None:
    """``send ID DLC B…`` (all hex) → a message, or ``None`` if malformed."""
    try:
        ident, dlc = words[1], int(words[2], 16)
        data = bytes(int(b, 16) for b in words[3:])
        arbitration_id = int(ident, 16)
    except (IndexError, ValueError):
        return None
    extended = len(ident) == 8
    if len(ident) not in (3, 8) or dlc != len(data) or dlc > 8:
        return None
    if arbitration_id > (0x1FFFFFFF if extended else 0x7FF):
        return None
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended,
                       timestamp=time.time())


def _format(msg: can.Message, stamp: float) -> str:
    """``msg`` as the server sends it, stamped ``stamp`` [s since the epoch]."""
    data = bytes(msg.data).hex().upper()
    if msg.is_error_frame:
        return f"< error {msg.arbitration_id:08X} {stamp:.6f} {data} >"
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"< frame {ident} {stamp:.6f} {data} >"
