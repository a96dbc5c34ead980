"""Everything the loop says to the outside: operator commands, telemetry, logs, recording.

:class:`ServiceLinks` is the one object the loop talks to for docs/design.md §2 steps 2 and 6. It
holds the Zenoh link and the recorder when they are configured and skips the parts that
are not, so the loop reads the same either way. It is handed values (a
:class:`~firmware_host.tick_record.TickRecord` per tick, status mappings, log lines) and
never reads the service. Telemetry payloads are built by :mod:`firmware_host.telemetry`
only when their stream is due, and recording is one non-blocking pipe write per tick.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from firmware_host.clock import LoopStats
from firmware_host.link.robot import QUERIES_PER_POLL, RobotLink
from firmware_host.recording.recorder import Recorder
from firmware_host.telemetry import (
    LEG_STREAM,
    TICK_STREAMS,
    Payload,
    health_payload,
    loop_payload,
    pose_payload,
    recorded_command,
    status_payload,
)
from firmware_host.tick_record import TickRecord

# The most commands the loop applies in one tick; more wait in the link's queue.
COMMANDS_PER_TICK = 8
# Queries per second the loop answers at least (most of a flood is refused by the rate
# limit, ~20 µs each): a 50 Hz loop takes 50 a tick, so a 1000/s flood never backs up
# into Zenoh, where a full queue would hold up every other message of the session.
QUERY_DRAIN_PER_S = 2500


@dataclass
class PendingCommand:
    """A command waiting for the loop; ``answer(ok, tick, state_or_error)`` sends its reply."""

    verb: str
    args: dict[str, object]
    answer: Callable[[bool, int, Mapping[str, object] | str], None]


class ServiceLinks:
    """Commands in; telemetry, status, log and the recording out."""

    def __init__(
        self,
        link: RobotLink | None = None,
        recorder: Recorder | None = None,
        echo_log: bool = True,
        rate_hz: float = 250.0,
    ) -> None:
        self.link = link
        self._queries_per_tick = max(QUERIES_PER_POLL, math.ceil(QUERY_DRAIN_PER_S / rate_hz))
        self.recorder = recorder
        self._echo_log = echo_log
        self.log_lines: list[tuple[float, str, str]] = []
        # The /tick "command" mapping, rebuilt only when the command in force changes.
        self._recorded: object = None
        self._recorded_stepped = False
        self._recorded_fields: Payload = {}
        # Per-joint health for ``telemetry/health`` (the hardware's, set once it is open).
        self.health: Callable[[], Payload] | None = None
        # The status payload and what it was built from, rebuilt only when that changes.
        self._status_of: tuple[object, object, object] = (None, None, None)
        self._status: Payload = {}

    # ------------------------------------------------------------------ step 2
    def poll_commands(self, t: float) -> list[PendingCommand]:
        """The commands to apply at service time ``t`` [s]; those the link refused for their
        arguments are recorded (at ``t``) as the loop's own refusals are."""
        if self.link is None:
            return []
        pending = [
            PendingCommand(c.verb, dict(c.args), _answerer(c))
            for c in self.link.poll(COMMANDS_PER_TICK, self._queries_per_tick)
        ]
        for refusal in self.link.refusals:
            self.record_command(t, refusal.verb, refusal.args, ok=False, reply=refusal.error)
        return pending

    def lease_expired(self, now: float) -> bool:
        return self.link is not None and self.link.lease_expired(now)

    # ------------------------------------------------------------------ step 6
    @property
    def wants_records(self) -> bool:
        """Whether anything takes tick records (without link and recorder the loop skips
        building them)."""
        return self.link is not None or self.recorder is not None

    def wants_legs(self, now: float) -> bool:
        """Whether this tick's record needs its leg states: for the recorder, or a stream
        that is due at ``now`` [s] and shows them."""
        if self.recorder is not None:
            return True
        link = self.link
        return link is not None and link.any_due(now) and link.due(LEG_STREAM, now)

    def publish(
        self, record: TickRecord, now: float, loop: LoopStats, overruns_total: int
    ) -> None:
        """Telemetry streams that are due, the status, and the tick to the recorder.
        ``now`` [s] monotonic wake time; ``loop`` the loop's statistics (for ``loop``)."""
        link = self.link
        if link is not None:
            if link.any_due(now):
                for stream, payload in TICK_STREAMS.items():
                    if link.due(stream, now):
                        link.publish(stream, payload(record), now)
                if link.due("loop", now):
                    snapshot = loop.snapshot()
                    link.publish("loop", loop_payload(record.tick, snapshot, overruns_total), now)
                if self.health is not None and link.due("health", now):
                    link.publish("health", health_payload(record.tick, self.health()), now)
                if record.pose is not None and link.due("pose", now):
                    link.publish("pose", pose_payload(record), now)
            link.status(self._status_payload(record), now)
        if self.recorder is not None:
            self._record(self.recorder, record)

    def _status_payload(self, record: TickRecord) -> Payload:
        """The status of ``record``: the last one while its mode, command (the same object)
        and faults are (a status changes a few times a run, and is sent every tick)."""
        mode, command, faults = record.mode, record.command, record.faults
        last_mode, last_command, last_faults = self._status_of
        if mode != last_mode or command is not last_command or faults != last_faults:
            self._status_of = (mode, command, faults)
            self._status = status_payload(mode, command, faults)
        return self._status

    def _record(self, recorder: Recorder, record: TickRecord) -> None:
        if record.command is not self._recorded or record.stepped != self._recorded_stepped:
            self._recorded, self._recorded_stepped = record.command, record.stepped
            self._recorded_fields = recorded_command(record)
        legs, attitude = record.legs, record.attitude
        assert legs is not None, "wants_legs is True with a recorder"
        recorder.tick(
            record.tick,
            record.t,
            dt=record.dt,
            lateness_us=record.lateness_us,
            mode=record.mode,
            gait=legs.gait,
            target=record.target,
            measured=record.measured,
            phase=legs.phase,
            amplitude=legs.amplitude,
            offset=legs.offset,
            feed=legs.feed,
            support=legs.support,
            duty=legs.duty,
            attitude=None if attitude is None else (attitude.roll, attitude.pitch, attitude.yaw),
            stale=attitude is None,
            command=self._recorded_fields,
            pose=record.pose,
        )

    def record_command(
        self, t: float, verb: str, args: Mapping[str, object], ok: bool, reply: Any
    ) -> None:
        if self.recorder is not None:
            body = {"ok": True, "state": reply} if ok else {"ok": False, "error": reply}
            self.recorder.command(t, verb, args, body)

    def status_changed(self, status: Payload, t: float, now: float) -> None:
        """The status changed within a tick: publish and record it now. ``t`` [s] service
        time, ``now`` [s] monotonic."""
        if self.link is not None:
            self.link.status(status, now)
        if self.recorder is not None:
            self.recorder.status(t, status)

    def log(self, t: float, level: str, message: str) -> None:
        self.log_lines.append((t, level, message))
        if self._echo_log:
            print(f"[{t:8.3f}] {level}: {message}", file=sys.stderr)
        if self.link is not None:
            self.link.log(level, message)
        if self.recorder is not None:
            self.recorder.log(t, level, "gaitd", message)

    def close(self) -> None:
        """Finish the recording and close the link; safe to call twice."""
        if self.recorder is not None:
            summary = self.recorder.close()
            if summary.dropped or summary.lost:
                print(
                    f"gaitd: recording kept {summary.recorded} records; "
                    f"{summary.dropped} dropped, {summary.lost} lost",
                    file=sys.stderr,
                )
            self.recorder = None
        if self.link is not None:
            self.link.close()
            self.link = None


def _answerer(command: Any) -> Callable[[bool, int, Mapping[str, object] | str], None]:
    def answer(ok: bool, tick: int, body: Mapping[str, object] | str) -> None:
        if ok:
            assert not isinstance(body, str)
            command.accept(tick, body)
        else:
            command.reject(str(body))

    return answer

