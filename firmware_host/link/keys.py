"""The Zenoh key space of one robot (docs/design.md §6, "Zenoh keys").

Every key starts with ``<prefix>/<robot-id>/`` (prefix ``gaitd`` unless configured), so
the robot id is always the second segment and access-control rules and wildcards such as
``gaitd/*/alive`` stay simple (docs/ref/runtime.md §1.4)::

    <prefix>/<id>/telemetry/joints|imu|cpg|loop|pose   publishers, JSON, congestion
                                                       control DROP (pose: gaitd sim only)
    <prefix>/<id>/status                          publisher, on change and at 1 Hz
    <prefix>/<id>/log                             publisher, log events
    <prefix>/<id>/cmd/<verb>                      one queryable on cmd/**, JSON arguments
    <prefix>/<id>/alive                           liveliness token
"""

from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_PREFIX = "gaitd"
STREAMS: tuple[str, ...] = ("joints", "imu", "cpg", "loop", "health", "pose")

_SEGMENT = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


def check_segment(value: str, what: str) -> str:
    """Return ``value`` if it is one literal key segment, else raise ``ValueError``.

    A robot id or prefix segment may hold letters, digits, ``_``, ``.`` and ``-``; no
    ``/``, no wildcard (``*``), no selector characters (``?``, ``$``, ``#``).
    """
    if not isinstance(value, str) or not _SEGMENT.match(value):
        raise ValueError(
            f"{what} {value!r} is not a valid key segment: use letters, digits, '_', '.' "
            "or '-' (no '/', '*', '?', '$' or '#')"
        )
    return value


def check_prefix(prefix: str) -> str:
    """Return ``prefix`` if it is one or more literal segments joined by ``/``."""
    if not isinstance(prefix, str) or not prefix:
        raise ValueError(f"key prefix {prefix!r} must be a non-empty string")
    for segment in prefix.split("/"):
        check_segment(segment, "key prefix segment")
    return prefix


@dataclass(frozen=True)
class RobotKeys:
    """All keys of robot ``robot_id`` under ``prefix``."""

    robot_id: str
    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        check_segment(self.robot_id, "robot id")
        check_prefix(self.prefix)

    @property
    def base(self) -> str:
        return f"{self.prefix}/{self.robot_id}"

    def telemetry(self, stream: str) -> str:
        """Key of telemetry ``stream`` (one of :data:`STREAMS`)."""
        if stream not in STREAMS:
            raise ValueError(f"unknown telemetry stream {stream!r}; known: {', '.join(STREAMS)}")
        return f"{self.base}/telemetry/{stream}"

    @property
    def telemetry_all(self) -> str:
        return f"{self.base}/telemetry/**"

    @property
    def status(self) -> str:
        return f"{self.base}/status"

    @property
    def log(self) -> str:
        return f"{self.base}/log"

    @property
    def alive(self) -> str:
        return f"{self.base}/alive"

    @property
    def cmd_all(self) -> str:
        """The one queryable's key expression."""
        return f"{self.base}/cmd/**"

    def cmd(self, verb: str) -> str:
        return f"{self.base}/cmd/{verb}"

    def verb_of(self, key: str) -> str | None:
        """The verb of a concrete command key of this robot, or ``None`` if ``key`` is not one.

        ``gaitd/hexapod/cmd/speed`` gives ``"speed"``; a key with a wildcard, another
        robot's id or more than one segment after ``cmd/`` gives ``None``.
        """
        head = f"{self.base}/cmd/"
        if not key.startswith(head):
            return None
        verb = key[len(head):]
        return verb if _SEGMENT.match(verb) else None


def alive_pattern(prefix: str = DEFAULT_PREFIX) -> str:
    """Liveliness key expression matching every robot under ``prefix``."""
    return f"{check_prefix(prefix)}/*/alive"


def robot_id_of_alive(key: str, prefix: str = DEFAULT_PREFIX) -> str | None:
    """The robot id in a liveliness key ``<prefix>/<id>/alive``, or ``None``."""
    head, tail = f"{prefix}/", "/alive"
    if not (key.startswith(head) and key.endswith(tail)):
        return None
    robot_id = key[len(head):-len(tail)]
    return robot_id if _SEGMENT.match(robot_id) else None
