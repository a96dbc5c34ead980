"""A small test-side robot that runs a fixed-rate loop over the real RobotLink.

It stands in for the service loop (issue 5) the way docs/design.md §2 describes stage 2 and 6:
poll commands, gate them through a mode table, ACK or refuse, check the lease, publish
telemetry and status. Everything crosses real Zenoh sessions on loopback TCP.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import zenoh
from loopback import free_port

from firmware_host.link import (
    CommandSpec,
    LinkConfig,
    LinkOverrides,
    LinkQuery,
    OperatorConfig,
    RobotLink,
)
from firmware_host.link.encoding import JSON

SPEC = CommandSpec(gaits=("tripod", "tetrapod", "wave"))
LEGS = ("FL", "ML", "RL", "FR", "MR", "RR")
RATE_HZ = 250.0
IN_ESTOP_ALLOWED = frozenset({"clear", "status", "estop", "renew"})
MODE_OF = {"walk": "walk", "stand": "stand", "stop": "stand", "rest": "rest", "estop": "estop"}


def endpoint(port: int, proto: str = "tcp") -> str:
    return f"{proto}/127.0.0.1:{port}"


class TestRobot:
    """The real :class:`RobotLink` driven by a 250 Hz loop in a thread."""

    __test__ = False  # not a pytest test class

    def __init__(
        self,
        robot_id: str,
        port: int,
        table: Mapping[str, object] | None = None,
        zenoh_config: Path | None = None,
        listen: str | None = None,
    ) -> None:
        zenoh_table = {"listen": [endpoint(port)], **(table or {})}
        overrides = LinkOverrides(
            config_file=zenoh_config, listen=(listen,) if listen else ()
        )
        self.config = LinkConfig.from_description(zenoh_table, robot_id, overrides)
        self.link = RobotLink.open(self.config, SPEC)
        self.state: dict[str, Any] = {
            "mode": "rest", "gait": "tripod", "speed": 1.0, "amplitude": 1.0, "heading": 0.0,
        }
        self.tick = 0
        self.applied: list[tuple[str, dict[str, Any]]] = []
        self.lateness_s: list[float] = []
        self.lease_expiries = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"test-robot-{robot_id}")
        self._thread.start()

    @property
    def endpoint(self) -> str:
        assert self.config.listen is not None
        return self.config.listen[0]

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return {"state": dict(self.state), "applied": list(self.applied)}

    def close(self) -> None:
        if self._thread.is_alive():
            self._stop.set()
            self._thread.join(timeout=5)
        self.link.close()

    def _run(self) -> None:
        period = 1.0 / RATE_HZ
        start = time.monotonic()
        k = 0
        while not self._stop.is_set():
            k += 1
            deadline = start + k * period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            self.lateness_s.append(now - deadline)
            self._tick(now)
            k = max(k, int((now - start) / period))  # skip missed deadlines, keep phase

    def _tick(self, now: float) -> None:
        link = self.link
        for command in link.poll(max_commands=4):
            with self._lock:
                error = self._forbidden(command.verb)
                if error is None:
                    self._apply(command.verb, command.args)
                    state = dict(self.state)
            if error is None:
                command.accept(self.tick, state)
            else:
                command.reject(error)
        if link.lease_expired(now):
            with self._lock:
                self.state["mode"] = "stand"
                self.lease_expiries += 1
        t = now
        phase = [(2 * math.pi * t + i) % (2 * math.pi) for i in range(len(LEGS))]
        if link.due("joints", now):
            link.publish("joints", {"tick": self.tick, "t": t, "joints": {
                "name": [f"{leg}_{j}" for leg in LEGS for j in ("yaw", "knee", "ankle")],
                "target": [0.1] * 18, "measured": [math.nan] * 18}}, now)
        if link.due("imu", now):
            link.publish("imu", {"tick": self.tick, "t": t, "attitude": {
                "roll": 0.01, "pitch": -0.02, "yaw": 0.3, "stale": False}}, now)
        if link.due("cpg", now):
            link.publish("cpg", {"tick": self.tick, "t": t, "legs": {
                "name": list(LEGS), "phase": phase,
                "support": [math.sin(p) > 0 for p in phase]}}, now)
        if link.due("loop", now):
            lateness = sorted(self.lateness_s[-250:]) or [0.0]
            link.publish("loop", {"tick": self.tick, "t": t, "rate_hz": RATE_HZ, "lateness_us": {
                "p50": round(lateness[len(lateness) // 2] * 1e6),
                "max": round(lateness[-1] * 1e6)}, "overruns": 0}, now)
        with self._lock:
            status = {"mode": self.state["mode"], "gait": self.state["gait"],
                      "command": {k: self.state[k] for k in ("speed", "amplitude", "heading")},
                      "faults": []}
        link.status(status, now)
        self.tick += 1

    def _forbidden(self, verb: str) -> str | None:
        if self.state["mode"] == "estop" and verb not in IN_ESTOP_ALLOWED:
            return f"in estop: {verb!r} is not allowed; send 'clear' first"
        return None

    def _apply(self, verb: str, args: dict[str, Any]) -> None:
        self.applied.append((verb, args))
        if verb in MODE_OF:
            self.state["mode"] = MODE_OF[verb]
        elif verb == "clear" and self.state["mode"] == "estop":
            self.state["mode"] = "rest"
        for name, value in args.items():
            if name in self.state:
                self.state[name] = value


class BareLink:
    """A RobotLink without a loop, on a clock the test sets, and a session dialling it.

    The robot's session also answers a test-only barrier key, so that a test can wait
    until every query it sent has reached the robot's FIFO before one single
    :meth:`RobotLink.poll`: Zenoh delivers one session's queries in order, and a second
    poll would refuse the commands the first returned ("did not answer").
    """

    BARRIER_KEY = "test/barrier"

    def __init__(self, table: dict[str, Any]) -> None:
        self.now = 100.0
        listen = endpoint(free_port())
        config = LinkConfig.from_description({"listen": [listen], **table}, "hexapod")
        robot_session = zenoh.open(config.zenoh_config())
        # Declared before the link's liveliness token, which is declared last: whoever
        # sees the token knows the barrier and the command queryables too.
        self._barrier = robot_session.declare_queryable(
            self.BARRIER_KEY, zenoh.handlers.FifoChannel(8)
        )
        self.link = RobotLink(robot_session, config, SPEC, clock=lambda: self.now)
        self.session = zenoh.open(OperatorConfig.from_cli([listen], None).zenoh_config())
        self._alive = self.session.liveliness().declare_subscriber(
            config.keys.alive, zenoh.handlers.FifoChannel(4), history=True
        )
        receive(self._alive, "the robot's liveliness token")  # routes to it are known now

    def send(self, verb: str, payload: bytes = b"{}") -> Any:
        """Issue a query without waiting; iterate the result for its replies."""
        return self.session.get(f"gaitd/hexapod/cmd/{verb}", payload=payload, timeout=3)

    def delivered(self) -> None:
        """Return once every query sent so far waits in the robot's FIFO (behind a barrier)."""
        pending = self.session.get(self.BARRIER_KEY, timeout=3)
        receive(self._barrier, "the barrier query").drop()  # finalised without a reply
        assert list(pending) == []

    def poll(self, max_commands: int = 16) -> list[LinkQuery]:
        """One :meth:`RobotLink.poll`, once every command sent so far has arrived."""
        self.delivered()
        return self.link.poll(max_commands)

    def close(self) -> None:
        self._alive.undeclare()
        self.session.close()
        self._barrier.undeclare()
        self.link.close()


def receive(source: zenoh.Subscriber | zenoh.Queryable, what: str, timeout: float = 5.0) -> Any:
    """The next item of a FIFO-channel subscriber or queryable, waiting up to ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while (item := source.try_recv()) is None:
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not arrive within {timeout} s")
        time.sleep(0.001)
    return item


def raw_get(
    session: zenoh.Session, key: str, payload: bytes | None, timeout: float = 3.0
) -> list[tuple[bool, dict[str, Any]]]:
    """Every reply to one query as ``(is_ok_reply, body)``; the query ends when finalised."""
    kwargs: dict[str, Any] = {"timeout": timeout, "encoding": JSON}
    if payload is not None:
        kwargs["payload"] = payload
    return [decode(reply) for reply in session.get(key, **kwargs)]


def decode(reply: zenoh.Reply) -> tuple[bool, dict[str, Any]]:
    """``(is_ok_reply, body)`` of one reply."""
    sample, error = reply.ok, reply.err
    payload = sample.payload if sample is not None else error.payload if error else None
    assert payload is not None
    return sample is not None, json.loads(payload.to_bytes())
