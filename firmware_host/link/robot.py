"""The robot side of the Zenoh link, called from the service's one control thread (issue 6).

::

    cfg  = LinkConfig.from_description(description["zenoh"], description["id"], overrides)
    link = RobotLink.open(cfg, CommandSpec(gaits=("tripod", "tetrapod", "wave")))
    ...every tick (docs/design.md §2)...
    for command in link.poll(max_commands=4):            # stage 2: never blocks
        error = state_machine.forbids(command)           # e.g. walk while in estop
        if error: command.reject(error)
        else:     state = apply(command); command.accept(tick, state)
    if link.lease_expired(now): stop_and_stand()
    link.publish("joints", {...}, now); link.status(state, now)   # stage 6: never blocks
    ...
    link.close()

No Python callback runs anywhere: commands wait in a bounded FIFO channel that
:meth:`RobotLink.poll` drains with ``try_recv``; telemetry puts use congestion control
DROP, so a slow or absent subscriber never stalls the loop. Every query gets exactly one
reply: refusals (bad JSON, unknown verb or field, wrong type, NaN, out of range, oversized,
over the rate limit) are answered inside :meth:`poll`; a command the service receives and
does not answer by the next poll is refused for it ("internal error ...").
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import zenoh

from firmware_host.link.commands import (
    MAX_PAYLOAD_BYTES,
    CommandError,
    CommandSpec,
    parse_command,
)
from firmware_host.link.config import LinkConfig, zenoh_message
from firmware_host.link.encoding import JSON, encode_json
from firmware_host.link.errors import LinkOpenError
from firmware_host.link.keys import STREAMS, RobotKeys
from firmware_host.link.lease import CommandLease
from firmware_host.link.rate import PeriodGate, TokenBucket

QUEUE_CAPACITY = 256
"""Queries the FIFO channel holds; beyond that Zenoh's receive side waits (back-pressure)."""
QUERIES_PER_POLL = 16
"""Most queries one poll handles (answers included), so a flood costs a bounded time per tick."""
STATUS_PERIOD_S = 1.0
LOG_LEVELS = ("debug", "info", "warning", "error", "fatal")
UNLIMITED_VERBS = frozenset({"estop"})
"""Verbs the rate limit never refuses: another operator's flood must not block an e-stop."""


@dataclass(frozen=True)
class LinkRefusal:
    """A command for a known verb that :meth:`RobotLink.poll` refused for its arguments
    (bad JSON, unknown field, wrong type, out of range): for the ``/command`` record."""

    verb: str
    args: dict[str, Any]  # the payload's JSON object, or {"payload": its text}
    error: str


@dataclass
class LinkCounters:
    """Totals since open, for loop statistics (counts)."""

    commands: int = 0  # returned by poll to the service
    refused: int = 0  # answered with an error inside poll (rate-limited included)
    rate_limited: int = 0
    unanswered: int = 0  # returned but not answered by the service before the next poll
    reply_failed: int = 0  # Zenoh refused a reply (the requester had already gone)
    published: int = 0
    publish_failed: int = 0


class LinkQuery:
    """One operator query that passed validation (``verb``, ``args``) and must get exactly
    one reply: :meth:`accept` or :meth:`reject`."""

    __slots__ = ("_link", "_query", "args", "key", "reply", "verb")

    def __init__(
        self, link: RobotLink, query: zenoh.Query, verb: str, args: dict[str, Any]
    ) -> None:
        self._link = link
        self._query = query
        self.key = str(query.key_expr)
        self.verb = verb
        self.args = args
        self.reply: dict[str, Any] | None = None
        """The reply sent, once answered (for the ``/command`` recording)."""

    @property
    def answered(self) -> bool:
        return self.reply is not None

    def accept(self, tick: int, state: Mapping[str, Any]) -> None:
        """ACK: the command takes effect at control tick ``tick`` leaving ``state``."""
        self._answer({"ok": True, "tick": tick, "state": state})
        self._link._lease.accepted(self.verb, self.args, self._link._clock())

    def reject(self, error: str) -> None:
        """Refuse the command with a reason a person can act on; it changed nothing."""
        self._answer({"ok": False, "error": error})

    def _answer(self, reply: dict[str, Any]) -> None:
        if self.reply is not None:
            raise RuntimeError(f"command {self.key} was already answered: {self.reply}")
        self.reply = reply
        self._link._send_reply(self._query, reply)

    def __repr__(self) -> str:
        return f"LinkQuery({self.verb!r}, {self.args!r}, answered={self.answered})"


class RobotLink:
    """The robot's Zenoh session: command queryable, telemetry, status, log, liveliness."""

    def __init__(
        self,
        session: zenoh.Session,
        config: LinkConfig,
        spec: CommandSpec,
        clock: Callable[[], float],
    ) -> None:
        self._session = session
        self._config = config
        self._spec = spec
        self._clock = clock
        self.keys: RobotKeys = config.keys
        self.counters = LinkCounters()
        self._bucket = TokenBucket(config.command_rate, config.command_burst)
        self._lease = CommandLease()
        self._gates = {s: PeriodGate(config.telemetry_hz.get(s, 0.0)) for s in STREAMS}
        self._next_due = min(g.next_due for g in self._gates.values())
        self._pending: list[LinkQuery] = []
        self.refusals: list[LinkRefusal] = []  # of the last poll
        self._last_status: Mapping[str, Any] | None = None
        self._next_status = 0.0
        self._closed = False

        def publisher(key: str, priority: zenoh.Priority) -> zenoh.Publisher:
            return session.declare_publisher(
                key,
                encoding=JSON,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=priority,
                express=False,
            )

        self._telemetry = {
            s: publisher(self.keys.telemetry(s), zenoh.Priority.DATA)
            for s in STREAMS
            if self._gates[s].rate > 0
        }
        self._status_pub = publisher(self.keys.status, zenoh.Priority.DATA_HIGH)
        self._log_pub = publisher(self.keys.log, zenoh.Priority.DATA_HIGH)
        self._queryable = session.declare_queryable(
            self.keys.cmd_all, zenoh.handlers.FifoChannel(QUEUE_CAPACITY)
        )
        # Last, so that whoever sees the robot alive can already command it.
        self._token = session.liveliness().declare_token(self.keys.alive)

    @classmethod
    def open(
        cls,
        config: LinkConfig,
        spec: CommandSpec,
        clock: Callable[[], float] = time.monotonic,
    ) -> RobotLink:
        """Open the session and declare everything. ``clock`` gives seconds (monotonic).

        ``now`` arguments elsewhere must be on the same clock. Raises
        :class:`LinkOpenError` if Zenoh cannot open (endpoint in use, unreadable
        certificate ...).
        """
        try:
            session = zenoh.open(config.zenoh_config())
        except zenoh.ZError as err:
            listen = ", ".join(config.listen or ()) or "the config file's endpoints"
            message = zenoh_message(err)
            raise LinkOpenError(
                f"cannot open the Zenoh session of robot {config.keys.robot_id!r} "
                f"(listen {listen}): {message}{_in_use_hint(message, config.listen or ())}"
            ) from err
        try:
            return cls(session, config, spec, clock)
        except BaseException:
            session.close()
            raise

    # -- commands (tick stage 2) ----------------------------------------------------

    def poll(self, max_commands: int, max_queries: int = QUERIES_PER_POLL) -> list[LinkQuery]:
        """Take up to ``max_commands`` valid commands from the queue without blocking.

        Invalid queries are answered here with an error reply and never returned. At most
        ``max_queries`` queries are handled per call; the rest wait in the FIFO. A slow loop
        passes more, so that it drains a flood as fast as it arrives.
        """
        self._finish_unanswered()
        self.refusals = []
        now = self._clock()
        commands: list[LinkQuery] = []
        for _ in range(max_queries):
            if len(commands) >= max_commands:
                break
            query = self._queryable.try_recv()
            if query is None:
                break
            command = self._admit(query, now)
            if command is not None:
                commands.append(command)
        self.counters.commands += len(commands)
        self._pending = commands
        return commands

    def lease_expired(self, now: float) -> bool:
        """``True`` once when a walking lease ran out at ``now`` (s): stop and stand."""
        return self._lease.expired(now)

    def _admit(self, query: zenoh.Query, now: float) -> LinkQuery | None:
        key = str(query.key_expr)
        verb = self.keys.verb_of(key)
        try:
            if verb is None:
                raise CommandError(
                    f"command key {key!r} must name this robot and one verb, "
                    f"e.g. {self.keys.cmd('stop')}"
                )
            if not query.parameters.is_empty():
                raise CommandError(
                    f"selector parameters ({query.parameters}) are not accepted; "
                    'send the arguments as a JSON payload, e.g. {"speed": 0.8}'
                )
            if verb not in UNLIMITED_VERBS and not self._bucket.take(now):
                self.counters.rate_limited += 1
                raise CommandError(
                    f"rate limit: more than {self._bucket.rate:g} commands/s "
                    f"(bursts of {self._bucket.burst}); not applied, retry later"
                )
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                args = parse_command(verb, payload, self._spec)
            except CommandError as err:
                self.refusals.append(LinkRefusal(verb, _sent_args(payload), str(err)))
                raise
        except CommandError as err:
            self.counters.refused += 1
            self._send_reply(query, {"ok": False, "error": str(err)})
            return None
        return LinkQuery(self, query, verb, args)

    def _finish_unanswered(self, reason: str | None = None) -> None:
        for command in self._pending:
            if not command.answered:
                self.counters.unanswered += 1
                command.reject(reason or "internal error: the service did not answer; not applied")
        self._pending = []

    def _send_reply(self, query: zenoh.Query, reply: Mapping[str, Any]) -> None:
        try:
            if reply["ok"]:
                query.reply(query.key_expr, encode_json(reply), encoding=JSON)
            else:
                query.reply_err(encode_json(reply), encoding=JSON)
        except zenoh.ZError:
            self.counters.reply_failed += 1
        finally:
            query.drop()

    # -- telemetry (tick stage 6) ---------------------------------------------------

    def due(self, stream: str, now: float) -> bool:
        """Whether :meth:`publish` of ``stream`` at ``now`` (s) would send: skip building it."""
        return self._gate(stream).due(now)

    def any_due(self, now: float) -> bool:
        """Whether any telemetry stream is :meth:`due` at ``now`` (s): one comparison, so
        that a tick between a stream's periods asks no stream (most ticks at 250 Hz)."""
        return now >= self._next_due

    def publish(self, stream: str, payload: Mapping[str, Any], now: float) -> bool:
        """Put ``payload`` on ``telemetry/<stream>`` if its rate allows at ``now`` (s).

        Returns whether it was sent. Never blocks (congestion control DROP).
        """
        if not self._gate(stream).take(now):
            return False
        self._next_due = min(g.next_due for g in self._gates.values())
        return self._put(self._telemetry[stream], encode_json(payload))

    def _gate(self, stream: str) -> PeriodGate:
        gate = self._gates.get(stream)
        if gate is None:
            raise ValueError(f"unknown telemetry stream {stream!r}; known: {', '.join(STREAMS)}")
        return gate

    def status(self, state: Mapping[str, Any], now: float) -> bool:
        """Publish ``state`` on ``status`` when it changed, and at least every second.

        Meant for the slow state (mode, gait, the command in force, faults): a field that
        changes every tick (the tick number) would publish it every tick.
        """
        if now < self._next_status and state == self._last_status:
            return False
        self._last_status = copy.deepcopy(dict(state))  # the caller may mutate in place
        self._next_status = now + STATUS_PERIOD_S
        return self._put(self._status_pub, encode_json(state))

    def log(self, level: str, message: str) -> None:
        """Publish a log event; ``level`` is one of :data:`LOG_LEVELS`."""
        if level not in LOG_LEVELS:
            raise ValueError(f"unknown log level {level!r}; known: {', '.join(LOG_LEVELS)}")
        event = {"level": level, "message": message, "time": time.time()}
        self._put(self._log_pub, encode_json(event))

    def _put(self, publisher: zenoh.Publisher, data: bytes) -> bool:
        try:
            publisher.put(data)
        except zenoh.ZError:
            self.counters.publish_failed += 1
            return False
        self.counters.published += 1
        return True

    # -- lifecycle --------------------------------------------------------------------

    def close(self) -> None:
        """Withdraw ``alive``, refuse whatever is still queued, close the session."""
        if self._closed:
            return
        self._closed = True
        try:
            self._token.undeclare()
            self._finish_unanswered("the robot is shutting down; not applied")
            while (query := self._queryable.try_recv()) is not None:
                self._send_reply(query, {"ok": False, "error": "the robot is shutting down"})
            self._queryable.undeclare()
        finally:
            self._session.close()

    def __enter__(self) -> RobotLink:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _in_use_hint(message: str, listen: tuple[str, ...]) -> str:
    """How to pick another port when Zenoh says the one asked for is taken (another gaitd
    there, most often): the same endpoint one port up, e.g. ``--listen tcp/127.0.0.1:7448``."""
    if "Address already in use" not in message:
        return ""
    taken = next((e for e in listen if e.rpartition(":")[2] in message), None)
    example = "tcp/127.0.0.1:7448"
    if taken is not None:
        head, _, port = taken.rpartition(":")
        example = f"{head}:{int(port) + 1}" if port.isdigit() and int(port) < 65535 else example
    return (f"; another program (a second gaitd?) listens there: pick another port with "
            f"--listen {example}, and give operators --connect {example}")


def _sent_args(payload: bytes) -> dict[str, Any]:
    """What a refused command carried, for its record: its JSON object, else (not an
    object, not JSON, or NaN/Infinity, which a record would write as null) its text."""
    text = payload[:MAX_PAYLOAD_BYTES].decode("utf-8", errors="replace")
    try:
        document = json.loads(text, parse_constant=_not_a_number)
    except ValueError:
        document = None
    return document if isinstance(document, dict) else {"payload": text}


def _not_a_number(name: str) -> float:
    raise ValueError(name)
