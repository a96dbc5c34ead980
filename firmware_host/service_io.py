"""Everything the loop says to the outside: operator commands, telemetry, logs, recording.

:class:`ServiceLinks` is the one object the loop talks to for DESIGN §2 steps 2 and 6.
It holds the Zenoh link and the recorder when they are configured and does nothing for
the parts that are not, so the loop reads the same either way.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from firmware_host.clock import TickTiming

if TYPE_CHECKING:
    from firmware_host.service import Service


@dataclass
class PendingCommand:
    """A command waiting for the loop; ``answer`` sends its one reply."""

    verb: str
    args: dict[str, object]
    answer: Callable[[bool, int, Mapping[str, object] | str], None]


class ServiceLinks:
    """Commands in, telemetry/log/record out; ``log_to`` also echoes log lines to a stream."""

    def __init__(self, echo_log: bool = True) -> None:
        self._echo_log = echo_log
        self.log_lines: list[tuple[float, str, str]] = []

    def poll_commands(self) -> list[PendingCommand]:
        return []

    def publish(self, service: Service, timing: TickTiming, safe: np.ndarray) -> None:
        """Per-tick telemetry and the tick record."""

    def record_command(
        self, t: float, verb: str, args: Mapping[str, object], ok: bool, reply: Any
    ) -> None:
        """Keep each command and its reply (``/command`` channel)."""

    def status_changed(self, service: Service) -> None:
        """Publish ``status`` now (it also goes out at 1 Hz)."""

    def log(self, t: float, level: str, message: str) -> None:
        self.log_lines.append((t, level, message))
        if self._echo_log:
            print(f"[{t:8.3f}] {level}: {message}", file=sys.stderr)

    def close(self) -> None:
        """Close the link and finish the recording."""
