"""The operator side of the Zenoh link: send commands, list robots, follow one robot.

Used by ``gaitd cmd``, ``gaitd list`` and ``gaitd watch`` (issue 6, "Operator side")::

    with OperatorLink.open(OperatorConfig.from_cli(["tcp/127.0.0.1:7447"], None)) as op:
        op.alive(timeout=1.0)                               # ["hexapod"]
        reply = op.command("hexapod", "gait", {"gait": "wave"}, timeout=2.0)
        reply.ok, reply.body                                # True, {"ok": true, "tick": ...}

Commands go out at priority INTERACTIVE_HIGH and express (unbatched); the robot's reply
carries the query's priority, so a telemetry burst (priority DATA) cannot hold back an ACK.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import zenoh

from firmware_host.link.config import OperatorConfig, zenoh_message
from firmware_host.link.encoding import JSON
from firmware_host.link.errors import CommandTimeoutError, LinkOpenError
from firmware_host.link.keys import RobotKeys, alive_pattern, robot_id_of_alive

LOG_LINES_KEPT = 5


@dataclass(frozen=True)
class CommandReply:
    """What a robot answered: ``body`` is the reply object, ``answers`` how many replied."""

    robot: str
    verb: str
    ok: bool
    body: Mapping[str, Any]
    answers: int = 1

    @property
    def error(self) -> str | None:
        return None if self.ok else str(self.body.get("error", "error reply without a reason"))


class OperatorLink:
    """An operator's Zenoh session: dials robots, listens on nothing."""

    def __init__(self, session: zenoh.Session, config: OperatorConfig) -> None:
        self._session = session
        self.config = config

    @classmethod
    def open(cls, config: OperatorConfig, require_peer: bool = True) -> OperatorLink:
        """Open the session; with ``require_peer`` fail unless some robot is reachable."""
        try:
            session = zenoh.open(config.zenoh_config())
        except zenoh.ZError as err:
            raise LinkOpenError(f"cannot open a Zenoh session: {zenoh_message(err)}") from err
        info = session.info
        if require_peer and not (info.peers_zid() or info.routers_zid()):
            session.close()
            where = ", ".join(config.connect or ()) or f"the endpoints of {config.config_file}"
            raise LinkOpenError(
                f"no robot reachable at {where}: is gaitd running there and listening? "
                "With --zenoh-config also check the certificates, user and password."
            )
        return cls(session, config)

    def keys(self, robot: str) -> RobotKeys:
        return RobotKeys(robot, self.config.prefix)

    def alive(self, timeout: float) -> list[str]:
        """Ids of the robots whose ``alive`` token is on the network, sorted, unique."""
        replies = self._session.liveliness().get(alive_pattern(self.config.prefix), timeout=timeout)
        robots = set()
        for reply in replies:
            if reply.ok is not None:
                robot = robot_id_of_alive(str(reply.ok.key_expr), self.config.prefix)
                if robot is not None:
                    robots.add(robot)
        return sorted(robots)

    def command(
        self, robot: str, verb: str, args: Mapping[str, Any], timeout: float
    ) -> CommandReply:
        """Send ``verb`` with JSON ``args`` to ``robot`` and wait up to ``timeout`` s.

        Raises :class:`CommandTimeoutError` if no robot answered.
        """
        replies = self._session.get(
            self.keys(robot).cmd(verb),
            payload=json.dumps(dict(args)),
            encoding=JSON,
            timeout=timeout,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            express=True,
        )
        answers = [_decode_reply(r) for r in replies]
        if not answers:
            raise CommandTimeoutError(
                f"no reply from robot {robot!r} to {verb!r} within {timeout:g} s: it is not "
                "running or not reachable, or its access control does not let you command it"
            )
        ok, body = answers[0]
        return CommandReply(robot, verb, ok, body, answers=len(answers))

    def feed(self, robot: str, streams: Sequence[str]) -> RobotFeed:
        """Follow ``robot``: its ``streams`` of telemetry, status, log and liveliness."""
        return RobotFeed(self._session, self.keys(robot), streams)

    def close(self) -> None:
        self._session.close()

    def __enter__(self) -> OperatorLink:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _decode_reply(reply: zenoh.Reply) -> tuple[bool, dict[str, Any]]:
    sample, error = reply.ok, reply.err
    if sample is not None:
        data = sample.payload.to_bytes()
    elif error is not None:
        data = error.payload.to_bytes()
    else:
        data = b""
    try:
        body = json.loads(data)
    except ValueError:
        body = None
    if not isinstance(body, dict):
        return False, {"ok": False, "error": f"unreadable reply {data[:80]!r}"}
    return sample is not None and body.get("ok") is True, body


@dataclass
class RobotView:
    """The latest of everything one robot sent; times are ``time.monotonic()`` seconds."""

    robot: str
    alive: bool = False
    status: dict[str, Any] | None = None
    telemetry: dict[str, dict[str, Any]] = field(default_factory=dict)
    log: deque[dict[str, Any]] = field(default_factory=lambda: deque(maxlen=LOG_LINES_KEPT))
    events: list[tuple[str, float]] = field(default_factory=list)  # ("alive" | "gone", t)
    samples: int = 0
    last_sample: float | None = None


class RobotFeed:
    """Subscriptions to one robot, drained by :meth:`poll` (no callbacks).

    Each stream has its own ring of two samples so a fast stream never pushes a slow one
    out; the view keeps the newest of each. Declarations name exact keys (not
    ``<id>/**``) so that a robot's access control, which matches declarations by
    inclusion, lets an observer subscribe.
    """

    def __init__(self, session: zenoh.Session, keys: RobotKeys, streams: Sequence[str]) -> None:
        ring = zenoh.handlers.RingChannel
        self.view = RobotView(keys.robot_id)
        self._streams = {s: session.declare_subscriber(keys.telemetry(s), ring(2)) for s in streams}
        self._status = session.declare_subscriber(keys.status, ring(2))
        self._log = session.declare_subscriber(keys.log, ring(64))
        self._alive = session.liveliness().declare_subscriber(keys.alive, ring(16), history=True)

    def poll(self) -> RobotView:
        """Take everything received since the last poll into :attr:`view`."""
        view, now = self.view, time.monotonic()
        while (sample := self._alive.try_recv()) is not None:
            view.alive = sample.kind == zenoh.SampleKind.PUT
            view.events.append(("alive" if view.alive else "gone", now))
        while (sample := self._status.try_recv()) is not None:
            view.status = self._take(sample, now)
        for stream, subscriber in self._streams.items():
            while (sample := subscriber.try_recv()) is not None:
                view.telemetry[stream] = self._take(sample, now)
        while (sample := self._log.try_recv()) is not None:
            view.log.append(self._take(sample, now))
        return view

    def _take(self, sample: zenoh.Sample, now: float) -> dict[str, Any]:
        self.view.samples += 1
        self.view.last_sample = now
        try:
            body = json.loads(sample.payload.to_bytes())
        except ValueError:
            body = None
        return body if isinstance(body, dict) else {"unreadable": sample.payload.to_string()[:80]}

    def close(self) -> None:
        for subscriber in (*self._streams.values(), self._status, self._log, self._alive):
            subscriber.undeclare()
