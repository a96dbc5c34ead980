"""Everything the loop says to the outside: operator commands, telemetry, logs, recording.

:class:`ServiceLinks` is the one object the loop talks to for docs/design.md §2 steps 2 and 6. It
holds the Zenoh link and the recorder when they are configured and skips the parts that
are not, so the loop reads the same either way. Telemetry payloads are only built when
their stream is due, and recording is one non-blocking pipe write per tick.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from firmware_host.clock import TickTiming
from firmware_host.link.robot import QUERIES_PER_POLL, RobotLink
from firmware_host.recording.recorder import Recorder

if TYPE_CHECKING:
    from firmware_host.service import Service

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

    # ------------------------------------------------------------------ step 2
    def poll_commands(self) -> list[PendingCommand]:
        if self.link is None:
            return []
        return [
            PendingCommand(c.verb, dict(c.args), _answerer(c))
            for c in self.link.poll(COMMANDS_PER_TICK, self._queries_per_tick)
        ]

    def lease_expired(self, now: float) -> bool:
        return self.link is not None and self.link.lease_expired(now)

    # ------------------------------------------------------------------ step 6
    def publish(self, service: Service, timing: TickTiming, safe: np.ndarray) -> None:
        now = timing.wake_ns / 1e9
        loco = service.locomotion
        attitude = service.tick_attitude
        measured = service.hardware.positions
        reading = service.hardware.attitude()
        if self.link is not None:
            link = self.link
            if link.due("joints", now):
                link.publish(
                    "joints",
                    {
                        "tick": service.tick,
                        "name": service.joint_names,
                        "target": safe.tolist(),
                        "measured": _nullable(measured),
                    },
                    now,
                )
            if link.due("imu", now):
                link.publish(
                    "imu",
                    {
                        "tick": service.tick,
                        "stale": reading is None,
                        **({} if reading is None else asdict(reading)),
                    },
                    now,
                )
            if link.due("cpg", now):
                link.publish(
                    "cpg",
                    {
                        "tick": service.tick,
                        "gait": loco.gait,
                        "leg": service.leg_names,
                        "phase": loco.phase[0].tolist(),
                        "amplitude": loco.amplitude[0].tolist(),
                        "offset": loco.offset[0].tolist(),
                        "feed": loco.feed[0].tolist(),
                        "support": loco.support[0].tolist(),
                        "duty": loco.duty,
                    },
                    now,
                )
            if link.due("loop", now):
                link.publish(
                    "loop",
                    {
                        "tick": service.tick,
                        **asdict(service.stats.snapshot()),
                        "overruns_total": service.clock.overruns,
                    },
                    now,
                )
            link.status(service.state(), now)
        if self.recorder is not None:
            stepped = service.tick_command
            pose = service.hardware.pose()
            self.recorder.tick(
                service.tick,
                service.t,
                dt=timing.dt_s,
                lateness_us=timing.lateness_ns / 1e3,
                mode=service.mode.value,
                gait=loco.gait,
                target=safe,
                measured=measured,
                phase=loco.phase[0],
                amplitude=loco.amplitude[0],
                offset=loco.offset[0],
                feed=loco.feed[0],
                support=loco.support[0],
                attitude=None
                if attitude is None
                else (attitude.roll, attitude.pitch, attitude.yaw),
                stale=reading is None,
                command={
                    **service.intent.as_dict(),
                    "stepped": stepped is not None,
                    "walking": stepped is not None and stepped.walking,
                },
                pose=None
                if pose is None
                else (pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw),
            )

    def record_command(
        self, t: float, verb: str, args: Mapping[str, object], ok: bool, reply: Any
    ) -> None:
        if self.recorder is not None:
            body = {"ok": True, "state": reply} if ok else {"ok": False, "error": reply}
            self.recorder.command(t, verb, args, body)

    def status_changed(self, service: Service) -> None:
        state = service.state()
        if self.link is not None:
            self.link.status(state, service.now)
        if self.recorder is not None:
            self.recorder.status(service.t, state)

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


def _nullable(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in values]
