"""A small socketcand server on 127.0.0.1: simulated CAN buses for a second process.

python-can's ``virtual`` interface does not cross processes, and tests must not use
multicast transports (docs/ref/mit-can.md §3), so a driver in another process reaches the
in-process ``virtual`` channels through this server with python-can's ``socketcand``
interface (``can.Bus(interface="socketcand", host="127.0.0.1", port=..., channel=...)``).

It speaks the subset of the socketcand protocol that the python-can 4.6 client uses
(``can/interfaces/socketcand/socketcand.py``)::

    server: < hi >
    client: < open NAME >        server: < ok >      (NAME must be served, else no answer
    client: < rawmode >          server: < ok >       and the client's handshake fails)
    client: < send 123 8 1 2 3 4 5 6 7 8 >           (id: 3 hex digits standard, 8 extended)
    server: < frame 123 1700000000.123456 0102030405060708 >
    server: < error 00000040 1700000000.123456 0000000000000000 >   (error frames)

Each client gets its own ``virtual`` bus on the channel its NAME maps to, so it sees every
other node there (the simulated motors) but not its own frames, like a socketcan socket.
The python-can client checks each handshake answer with one ``recv``, so after the last
``< ok >`` the server waits :data:`HANDSHAKE_GRACE` before forwarding bus traffic.

Not implemented: BCM mode, control mode, ``echo``, filters, beacons (UDP discovery).
Malformed messages are counted in :attr:`SocketcandServer.bad_messages`: answered with
``< error … >`` during the handshake (the client then fails with that text), dropped in raw
mode (where the python-can client could not parse an error message).
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import TracebackType

import can

HOST = "127.0.0.1"
HANDSHAKE_GRACE = 0.05  # [s]
_POLL = 0.05  # [s] how often blocked threads look at the stop flag
_MAX_MESSAGE = 256  # longest client message accepted before the buffer is dropped


@dataclass
class _Client:
    conn: socket.socket
    stop: threading.Event = field(default_factory=threading.Event)
    bus: can.BusABC | None = None
    threads: list[threading.Thread] = field(default_factory=list)


class SocketcandServer:
    """Serve ``channels`` (socketcand bus name → in-process ``virtual`` channel) on
    127.0.0.1:``port`` (0 picks a free port; see :attr:`port`)."""

    def __init__(self, channels: Mapping[str, str], port: int = 0) -> None:
        if not channels:
            raise ValueError("a socketcand server needs at least one channel")
        self._channels = dict(channels)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((HOST, port))
        except OSError:
            self._listener.close()
            raise
        self._listener.listen()
        self._listener.settimeout(_POLL)
        self.port: int = self._listener.getsockname()[1]
        self.bad_messages = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._clients: list[_Client] = []
        self._acceptor: threading.Thread | None = None

    def start(self) -> None:
        """Accept clients from a background thread until :meth:`close`."""
        if self._acceptor is not None:
            raise RuntimeError("the socketcand server is already running")
        self._acceptor = threading.Thread(target=self._accept, name="socketcand-accept")
        self._acceptor.start()

    def close(self) -> None:
        """Disconnect every client, stop all threads, release the port."""
        self._stop.set()
        if self._acceptor is not None:
            self._acceptor.join()
            self._acceptor = None
        self._listener.close()
        with self._lock:
            clients, self._clients = self._clients, []
        for client in clients:
            self._drop(client)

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

    # --- threads ---------------------------------------------------------------------

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                self._reap()
                continue
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.settimeout(_POLL)
            client = _Client(conn)
            reader = threading.Thread(target=self._read, args=(client,), name="socketcand-rx")
            client.threads.append(reader)
            with self._lock:
                self._clients.append(client)
            reader.start()

    def _read(self, client: _Client) -> None:
        """Handshake, then turn ``< send … >`` messages into frames on the bus."""
        buffer = ""
        state = "open"
        try:
            client.conn.sendall(b"< hi >")
            while not (client.stop.is_set() or self._stop.is_set()):
                try:
                    chunk = client.conn.recv(4096)
                except TimeoutError:
                    continue
                if not chunk:
                    return  # the client hung up
                buffer += chunk.decode("ascii", errors="replace")
                messages, buffer = _split(buffer)
                for text in messages:
                    state = self._on_message(client, state, text)
                if len(buffer) > _MAX_MESSAGE:
                    self.bad_messages += 1
                    buffer = ""
        except OSError:
            return  # connection reset or closed by close()
        finally:
            client.stop.set()

    def _write(self, client: _Client) -> None:
        """Forward every frame on the client's bus as ``< frame … >`` / ``< error … >``."""
        assert client.bus is not None
        if client.stop.wait(HANDSHAKE_GRACE):
            return
        while not (client.stop.is_set() or self._stop.is_set()):
            try:
                msg = client.bus.recv(timeout=_POLL)
                if msg is not None:
                    client.conn.sendall(_format(msg).encode("ascii"))
            except (OSError, can.CanError):
                client.stop.set()
                return

    # --- protocol --------------------------------------------------------------------

    def _on_message(self, client: _Client, state: str, text: str) -> str:
        """Act on one client message in handshake ``state``; the next state."""
        words = text.split()
        if state == "raw":
            msg = _parse_send(words) if words[:1] == ["send"] else None
            if msg is None or client.bus is None:
                self.bad_messages += 1
            else:
                client.bus.send(msg, timeout=0)
            return state
        if state == "open" and len(words) == 2 and words[0] == "open":
            channel = self._channels.get(words[1])
            if channel is not None:
                client.bus = can.Bus(interface="virtual", channel=channel)
                client.conn.sendall(b"< ok >")
                return "mode"
            served = ", ".join(sorted(self._channels))
            error = f"< error unknown bus {words[1]}, this server has {served} >"
        elif state == "mode" and words == ["rawmode"]:
            client.conn.sendall(b"< ok >")
            writer = threading.Thread(target=self._write, args=(client,), name="socketcand-tx")
            client.threads.append(writer)
            writer.start()
            return "raw"
        else:
            error = f"< error expected {state} in the handshake, got {text[:40]} >"
        # During the handshake the python-can client waits for exactly one answer, so an
        # error is answered (its handshake then fails with this text) instead of dropped.
        self.bad_messages += 1
        client.conn.sendall(error.encode("ascii", errors="replace"))
        return state

    def _reap(self) -> None:
        """Release the clients that hung up."""
        with self._lock:
            done = [c for c in self._clients if c.stop.is_set()]
            self._clients = [c for c in self._clients if not c.stop.is_set()]
        for client in done:
            self._drop(client)

    def _drop(self, client: _Client) -> None:
        client.stop.set()
        for thread in client.threads:
            thread.join()
        client.conn.close()
        if client.bus is not None:
            client.bus.shutdown()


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
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended)


def _format(msg: can.Message) -> str:
    data = bytes(msg.data).hex().upper()
    if msg.is_error_frame:
        return f"< error {msg.arbitration_id:08X} {msg.timestamp:.6f} {data} >"
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"< frame {ident} {msg.timestamp:.6f} {data} >"
