"""A test viewer speaking the Foxglove WebSocket protocol, as the Foxglove app does.

Subprotocol ``foxglove.sdk.v1`` (what the foxglove-sdk server accepts; the app offers it
beside the older ``foxglove.websocket.v1``). Text frames are JSON with an ``op``:
``serverInfo`` first, then ``advertise`` with the channels (id, topic, encoding,
schemaName, schema, schemaEncoding); the client sends ``subscribe`` with its own
subscription ids. Message data is binary: opcode 0x01, uint32 subscription id, uint64
timestamp [ns], both little-endian, then the payload (foxglove/ws-protocol docs/spec.md).
"""

from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")


@dataclass
class Received:
    """What one viewer got: per topic, (receive time [s monotonic], log time [ns], message)."""

    messages: dict[str, list[tuple[float, int, Any]]] = field(default_factory=dict)

    def of(self, topic: str) -> list[Any]:
        return [m for _, _, m in self.messages.get(topic, [])]


def dial(url: str) -> ClientConnection:
    """A connection to enter with ``with`` (no keepalive pings: a test reads in bursts)."""
    return connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10, ping_interval=None)


class Viewer:
    """One open connection: :meth:`subscribe_all`, then :meth:`collect`."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.server_info: dict[str, Any] = json.loads(self.ws.recv(timeout=10))
        self.channels: dict[int, dict[str, Any]] = {}
        self._topic_of: dict[int, str] = {}
        self.received = Received()

    def advertised(self, wait: float = 5.0) -> dict[str, dict[str, Any]]:
        """The channels by topic, once advertised (waits up to ``wait`` s for the first)."""
        deadline = time.monotonic() + wait
        while not self.channels and time.monotonic() < deadline:
            self._read(deadline - time.monotonic())
        return {c["topic"]: c for c in self.channels.values()}

    def subscribe_all(self) -> None:
        subscriptions = [{"id": k, "channelId": cid} for k, cid in enumerate(self.channels)]
        self._topic_of = {k: self.channels[cid]["topic"] for k, cid in enumerate(self.channels)}
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def collect(self, seconds: float) -> Received:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._read(deadline - time.monotonic())
        return self.received

    def _read(self, timeout: float) -> None:
        try:
            frame = self.ws.recv(timeout=max(0.0, timeout))
        except TimeoutError:
            return
        if isinstance(frame, str):
            body = json.loads(frame)
            if body["op"] == "advertise":
                self.channels.update({c["id"]: c for c in body["channels"]})
            return
        opcode, subscription, log_ns = _HEADER.unpack_from(frame)
        assert opcode == MESSAGE_DATA, f"unexpected binary opcode {opcode}"
        topic = self._topic_of[subscription]
        message = json.loads(frame[_HEADER.size:])
        self.received.messages.setdefault(topic, []).append((time.monotonic(), log_ns, message))
