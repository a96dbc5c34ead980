"""The Foxglove WebSocket server of the live view, and the loop that feeds it (issue 14).

One :class:`LiveServer` per ``gaitd foxglove``: a ``foxglove-sdk`` WebSocket server in
its own :class:`foxglove.Context`, with one JSON channel per topic of
:data:`~firmware_host.liveview.schemas.LIVE_CHANNELS`. Each channel's schema is stored
byte for byte as the recording stores it (:func:`firmware_host.recording.schemas.schema_bytes`).
The SDK serves any number of viewers, each getting what it subscribed to; it drops the
oldest data for a viewer that falls behind, never holding up the others.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import foxglove

from firmware_host.link.operator import RobotView
from firmware_host.liveview.schemas import LIVE_CHANNELS
from firmware_host.liveview.translate import LiveTranslator
from firmware_host.recording.schemas import schema_bytes

POLL_PERIOD_S = 0.01
"""How often the Zenoh feed is drained: four times the default 25 Hz of the streams (the
feed keeps the newest sample of each stream, so a stream faster than this is thinned)."""
DESCRIPTION_PERIOD_S = 1.0
"""``/robot_description`` is sent again every second: a viewer that connects later gets
the URDF within a second (a live channel keeps no last message)."""


class LiveServer:
    """A Foxglove WebSocket server on ``host``:``port`` (0: any free port)."""

    def __init__(self, host: str, port: int, name: str) -> None:
        self.context = foxglove.Context()
        self.channels = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=schema["title"], encoding="jsonschema",
                                       data=schema_bytes(schema)),
                message_encoding="json",
                context=self.context,
            )
            for topic, schema in LIVE_CHANNELS.items()
        }
        self._server = foxglove.start_server(name=name, host=host, port=port,
                                             context=self.context)

    @property
    def port(self) -> int:
        return self._server.port

    def log(self, topic: str, message: dict[str, Any], ns: int) -> None:
        self.channels[topic].log(message, log_time=ns)

    def close(self) -> None:
        self._server.stop()
        for channel in self.channels.values():
            channel.close()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def serve(poll: Callable[[], RobotView], translator: LiveTranslator, server: LiveServer,
          urdf: str, running: Callable[[], bool]) -> None:
    """Drain the feed into the server every :data:`POLL_PERIOD_S` while ``running()``."""
    next_description = time.monotonic()
    while running():
        ns = time.time_ns()
        for topic, message in translator.take(poll(), ns):
            server.log(topic, message, ns)
        now = time.monotonic()
        if now >= next_description:
            server.log("/robot_description", {"data": urdf}, ns)
            next_description = now + DESCRIPTION_PERIOD_S
        time.sleep(POLL_PERIOD_S)
