"""The service's step 6 sends what the payload builders make, whatever it skips (issue 13).

:class:`~firmware_host.service_io.ServiceLinks` asks no stream on a tick none is due
(``RobotLink.any_due``) and keeps the status payload while its mode, command and faults
stay. Both must be invisible on the wire: two robot links on loopback take the same tick
records, one through ``ServiceLinks.publish``, the other through the plain loop (every
stream asked, a fresh status every tick), and subscribers receive the same messages.
"""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh
from linkrig import LEGS, BareLink

from controllers.locomotion import Attitude, GaitCommand
from firmware_host.clock import LoopStats, TickTiming
from firmware_host.link import STREAMS, RobotLink
from firmware_host.recording.records import RecordLayout
from firmware_host.service_io import ServiceLinks
from firmware_host.telemetry import TICK_STREAMS, loop_payload, pose_payload, status_payload
from firmware_host.tick_record import LegStates, TickRecord

JOINTS = tuple(f"{leg}_{j}" for leg in LEGS for j in ("yaw", "knee", "ankle"))
LAYOUT = RecordLayout("hexapod", JOINTS, LEGS)
# A 7 Hz stream falls on other ticks than the 25 and 50 Hz ones.
RATES = {"joints": 25.0, "imu": 50.0, "cpg": 7.0, "loop": 5.0, "pose": 25.0}


def _plain_publish(
    link: RobotLink, record: TickRecord, now: float, loop: LoopStats, overruns: int
) -> None:
    """Step 6 without shortcuts: every stream asked, the status built every tick."""
    for stream, payload in TICK_STREAMS.items():
        if link.due(stream, now):
            link.publish(stream, payload(record), now)
    if link.due("loop", now):
        link.publish("loop", loop_payload(record.tick, loop.snapshot(), overruns), now)
    if record.pose is not None and link.due("pose", now):
        link.publish("pose", pose_payload(record), now)
    link.status(status_payload(record.mode, record.command, record.faults), now)


def _records(rng: random.Random) -> list[tuple[float, TickRecord]]:
    """Three seconds of a 250 Hz run with jitter and a 0.3 s stall: stand, walk, a new
    command while walking, an e-stop whose faults grow, clear, the first command again (a
    new, equal object)."""
    first, faster = GaitCommand("tripod"), GaitCommand("tripod", speed=1.5)
    again = GaitCommand("tripod")
    lost = {"joint": "FL_knee", "reason": "no reply for 0.100 s", "since": 1.5e9}
    also = {"joint": "FL_ankle", "reason": "no reply for 0.100 s", "since": 1.6e9}
    phases = [
        (100, "stand", first, ()),
        (300, "walk", first, ()),
        (500, "walk", faster, ()),
        (550, "estop", faster, (lost,)),
        (600, "estop", faster, (lost, also)),
        (700, "stand", again, ()),
        (750, "stand", faster, ()),
    ]
    out = []
    now = 100.0
    for k in range(750):
        now += 0.004 + rng.uniform(-0.0005, 0.0005) + (0.3 if k == 400 else 0.0)
        mode, command, faults = next(p[1:] for p in phases if k < p[0])
        phase = np.linspace(0.0, 6.0, len(LEGS)) + k * 0.01
        measured = np.sin(np.arange(len(JOINTS)) + k * 0.02)
        if k % 90 == 0:
            measured[3] = math.nan  # a joint not heard from
        out.append((now, TickRecord(
            LAYOUT, k, k * 0.004, 0.004, 55.0, mode, command, mode == "walk",
            None if k % 60 < 5 else Attitude(0.01 * k, -0.02, 0.3),
            np.cos(np.arange(len(JOINTS)) + k * 0.02), measured,
            LegStates("tripod", phase % (2 * math.pi), np.ones(len(LEGS)),
                      np.zeros(len(LEGS)), 0.01 * np.sin(phase), np.sin(phase) > 0, 0.5),
            None if k % 200 < 20 else (0.001 * k, 0.0, 0.1, 0.0, 0.0, 0.01),  # a pose, mostly
            faults,
        )))
    return out


def _subscribe(rig: BareLink) -> zenoh.Subscriber:
    return rig.session.declare_subscriber("gaitd/hexapod/**", zenoh.handlers.FifoChannel(1 << 14))


def _take(subscriber: zenoh.Subscriber) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    while (sample := subscriber.try_recv()) is not None:
        out.setdefault(str(sample.key_expr), []).append(json.loads(sample.payload.to_bytes()))
    return out


def test_service_links_send_the_same_messages_as_the_plain_loop(
    bare: Callable[..., BareLink],
) -> None:
    via, plain = bare(telemetry=RATES), bare(telemetry=RATES)
    links = ServiceLinks(via.link, echo_log=False)
    loop = LoopStats(0.004)
    subscribers = [_subscribe(via), _subscribe(plain)]
    time.sleep(0.5)  # the robots have the subscriptions before they publish
    rng = random.Random(13)
    for k, (now, record) in enumerate(_records(rng)):
        loop.record(TickTiming(k, 0, round(now * 1e9), 55_000, 0.004, 0), 40_000)
        links.publish(record, now, loop, k // 100)
        _plain_publish(plain.link, record, now, loop, k // 100)
        if k % 25 == 0:
            time.sleep(0.002)  # a paced loop, not one burst
    time.sleep(0.5)  # the last puts are on their way
    sent, expected = (_take(s) for s in subscribers)
    for s in subscribers:
        s.undeclare()
    # health comes from the hardware (ServiceLinks.health), not from the tick records
    assert set(expected) == {f"gaitd/hexapod/telemetry/{s}" for s in STREAMS
                             if s != "health"} | {"gaitd/hexapod/status"}
    for key, messages in expected.items():
        assert sent.get(key) == messages, key
    statuses = [(s["mode"], s["speed"], len(s["faults"])) for s in expected["gaitd/hexapod/status"]]
    assert {("walk", 1.0, 0), ("walk", 1.5, 0), ("estop", 1.5, 1), ("estop", 1.5, 2),
            ("stand", 1.0, 0), ("stand", 1.5, 0)} <= set(statuses)
