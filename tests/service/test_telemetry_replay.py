"""Live telemetry and its replay are the same payloads, field by field (issue 13).

The real service walks the simulated hexapod with its Zenoh link on loopback and a real
MCAP recording; a subscriber keeps every telemetry and status payload. Then the
recording is republished through a second robot link (``gaitd replay --publish``'s
path) and received the same way. Both are built by ``firmware_host/telemetry.py`` from a
``TickRecord``, live from the tick's own, replayed from one rebuilt out of the file: any
field the recording cannot rebuild (the ``cpg`` stream's ``duty`` could not, before) is a
failure naming the stream, tick and field.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import zenoh
from loopback import free_endpoint
from simrun import shipped

from controllers.gaits import gaits_for
from firmware_host.app import layout_of
from firmware_host.description.model import RobotDescription
from firmware_host.link import CommandSpec, LinkConfig, LinkOverrides, OperatorConfig, RobotLink
from firmware_host.recording.reader import read_recording
from firmware_host.replay import publish
from firmware_host.runner import open_links, run_service
from firmware_host.service import walk_when_standing
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow  # end-to-end: a simulated walk, then its replay in real time

TICK_STREAMS = ("joints", "imu", "cpg")
# Faster than the 50 Hz loop, so that no tick is skipped by a stream's rate gate, live or
# replayed (the replay keeps the recorded timing, give or take the machine's load).
STREAM_HZ = 500.0


class Received:
    """Every payload on one robot's telemetry and status keys, by stream."""

    def __init__(self, endpoint: str, robot_id: str) -> None:
        self.session = zenoh.open(OperatorConfig.from_cli([endpoint], None).zenoh_config())
        self._subscriber = self.session.declare_subscriber(
            f"gaitd/{robot_id}/**", zenoh.handlers.FifoChannel(1 << 16)
        )
        time.sleep(0.5)  # the robot has the declaration before it publishes

    def take(self) -> dict[str, list[dict[str, Any]]]:
        time.sleep(0.5)  # the last puts are on their way
        out: dict[str, list[dict[str, Any]]] = {}
        while (sample := self._subscriber.try_recv()) is not None:
            stream = str(sample.key_expr).rsplit("/", 1)[1]
            out.setdefault(stream, []).append(json.loads(sample.payload.to_bytes()))
        return out

    def close(self) -> None:
        self._subscriber.undeclare()
        self.session.close()


@pytest.fixture
def description() -> RobotDescription:
    base = shipped("hexapod")
    telemetry = dict.fromkeys(TICK_STREAMS, STREAM_HZ) | {"loop": 1.0}
    return replace(base, zenoh={**base.zenoh, "telemetry": telemetry})


@pytest.fixture
def sessions() -> Iterator[list[Received]]:
    opened: list[Received] = []
    yield opened
    for received in opened:
        received.close()


def _live(description: RobotDescription, path: Path, opened: list[Received]
          ) -> dict[str, list[dict[str, Any]]]:
    endpoint = free_endpoint()
    links = open_links(description, network=True, overrides=LinkOverrides(listen=(endpoint,)),
                       record=str(path), echo_log=False)
    try:
        opened.append(Received(endpoint, description.robot_id))
        logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
        with SimulatedRobot(description) as sim:
            summary = run_service(sim.description, links, duration=3.5,
                                  script=walk_when_standing())
    finally:
        links.close()
    assert summary.faults == []
    return opened[-1].take()


def _replayed(description: RobotDescription, path: Path, opened: list[Received]
              ) -> dict[str, list[dict[str, Any]]]:
    endpoint = free_endpoint()
    config = LinkConfig.from_description(description.zenoh, description.robot_id,
                                         LinkOverrides(listen=(endpoint,)),
                                         Path(description.source))
    link = RobotLink.open(config, CommandSpec(gaits=tuple(gaits_for(layout_of(description)))))
    try:
        opened.append(Received(endpoint, description.robot_id))

        ticks = 0

        def put(stream: str, payload: dict[str, Any]) -> None:
            # Each tick one period of the fastest gate after the last: the rate gates pass
            # them all however the machine's load bunches the replay up.
            nonlocal ticks
            ticks += stream == "joints"
            now = ticks / STREAM_HZ
            if stream == "status":
                link.status(payload, now)
            else:
                link.publish(stream, payload, now)

        recording = read_recording(path)
        assert publish(recording, put, speed=10.0) == len(recording.ticks)
        return opened[-1].take()
    finally:
        link.close()


def _first_difference(stream: str, live: dict[str, Any], again: dict[str, Any]) -> str | None:
    for key in sorted(live.keys() | again.keys()):
        if live.get(key, "<absent>") != again.get(key, "<absent>"):
            return (f"{stream} tick {live.get('tick')}: field {key!r} live "
                    f"{live.get(key, '<absent>')!r}, replayed {again.get(key, '<absent>')!r}")
    return None


def _distinct(statuses: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for status in statuses:
        if not out or out[-1] != status:
            out.append(status)
    return out


def test_replayed_telemetry_is_the_live_telemetry_field_by_field(
    description: RobotDescription, tmp_path: Path, sessions: list[Received]
) -> None:
    path = tmp_path / "walk.mcap"
    live = _live(description, path, sessions)
    again = _replayed(description, path, sessions)
    walked = False
    for stream in TICK_STREAMS:
        live_by_tick = {p["tick"]: p for p in live.get(stream, [])}
        again_by_tick = {p["tick"]: p for p in again.get(stream, [])}
        common = sorted(live_by_tick.keys() & again_by_tick.keys())
        assert len(common) >= 0.9 * len(live_by_tick) > 100, (stream, len(common))
        for tick in common:
            difference = _first_difference(stream, live_by_tick[tick], again_by_tick[tick])
            assert difference is None, difference
        walked |= any(max(p["amplitude"]) > 0.1 for p in live.get("cpg", []))
    assert walked, "the run never walked: nothing was compared while walking"
    modes = [s["mode"] for s in _distinct(live["status"])]
    assert {"stand", "walk", "unloaded"} <= set(modes)
    assert _distinct(again["status"]) == _distinct(live["status"])
