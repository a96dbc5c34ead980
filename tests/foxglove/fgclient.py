"""A test viewer speaking the Foxglove WebSocket protocol, as the Foxglove app does.

Subprotocol ``foxglove.sdk.v1`` (what the foxglove-sdk server accepts; the app offers it
beside the older ``foxglove.websocket.v1``). Text frames are JSON with an ``op``:
``serverInfo`` first, then ``advertise`` with the channels (id, topic, encoding,
schemaName, schema, schemaEncoding); the client sends ``subscribe`` with its own
subscription ids. Message data is binary: opcode 0x01, uint32 subscription id, uint64
timestamp [ns], both little-endian, then the payload (the spec of foxglove/ws-protocol).

Like the app, a viewer reads all the time (a thread): a client that stops reading has
the server drop its oldest messages, which is the server's right, not a failure.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from collections.abc import Iterable
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")


def dial(url: str) -> ClientConnection:
    """A connection to enter with ``with``."""
    return connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10)


class Received:
    """What a viewer got: per topic, (receive time [s monotonic], log time [ns], message)."""

    def __init__(self, messages: dict[str, list[tuple[float, int, Any]]]) -> None:
        self.messages = messages

    def of(self, topic: str) -> list[Any]:
        return [m for _, _, m in self.messages.get(topic, [])]


class Viewer:
    """One open connection, read by a thread until it closes: :meth:`advertised`,
    :meth:`subscribe_all`, then :meth:`collect` what arrives."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.server_info: dict[str, Any] = json.loads(ws.recv(timeout=10))
        self._lock = threading.Lock()
        self._channels: dict[int, dict[str, Any]] = {}
        self._topic_of: dict[int, str] = {}
        self._messages: dict[str, list[tuple[float, int, Any]]] = {}
        self._reader = threading.Thread(target=self._read, name="fgclient", daemon=True)
        self._reader.start()

    def advertised(self, topics: Iterable[str], wait: float = 10.0) -> dict[str, dict[str, Any]]:
        """The channels by topic, once ``topics`` are all advertised (or ``wait`` s passed)."""
        deadline = time.monotonic() + wait
        while True:
            with self._lock:
                channels = {c["topic"]: c for c in self._channels.values()}
            if set(topics) <= set(channels) or time.monotonic() > deadline:
                return channels
            time.sleep(0.02)

    def subscribe_all(self) -> None:
        with self._lock:
            ids = list(self._channels)
            self._topic_of = {k: self._channels[cid]["topic"] for k, cid in enumerate(ids)}
        subscriptions = [{"id": k, "channelId": cid} for k, cid in enumerate(ids)]
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def collect(self, seconds: float) -> Received:
        """Everything received so far, after ``seconds`` more."""
        time.sleep(seconds)
        with self._lock:
            return Received({t: list(m) for t, m in self._messages.items()})

    def close(self) -> None:
        self.ws.close()
        self._reader.join(timeout=10)

    def _read(self) -> None:
        while True:
            try:
                frame = self.ws.recv()
            except ConnectionClosed:
                return
            if isinstance(frame, str):
                body = json.loads(frame)
                if body["op"] == "advertise":
                    with self._lock:
                        self._channels.update({c["id"]: c for c in body["channels"]})
                continue
            opcode, subscription, log_ns = _HEADER.unpack_from(frame)
            assert opcode == MESSAGE_DATA, f"unexpected binary opcode {opcode}"
            message = json.loads(frame[_HEADER.size:])
            with self._lock:
                topic = self._topic_of[subscription]
                self._messages.setdefault(topic, []).append((time.monotonic(), log_ns, message))
