"""The Zenoh link between a robot and its operators (issue 6; docs/design.md §2 stages 2 and 6, §5).

Robot side, called from the one control thread: :class:`RobotLink` (commands polled from a
bounded channel, telemetry with congestion control DROP, status, log, liveliness).
Operator side: :class:`OperatorLink` (commands, robot list, a polled feed of one robot).
Configuration from the robot description's ``[zenoh]`` table: :class:`LinkConfig`.
"""

from firmware_host.link.commands import VERBS, CommandError, CommandSpec, Range
from firmware_host.link.config import LinkConfig, LinkOverrides, OperatorConfig
from firmware_host.link.errors import (
    CommandTimeoutError,
    LinkConfigError,
    LinkError,
    LinkOpenError,
)
from firmware_host.link.keys import STREAMS, RobotKeys
from firmware_host.link.operator import CommandReply, OperatorLink, RobotFeed, RobotView
from firmware_host.link.robot import LinkCounters, LinkQuery, RobotLink

__all__ = [
    "STREAMS",
    "VERBS",
    "CommandError",
    "CommandReply",
    "CommandSpec",
    "CommandTimeoutError",
    "LinkConfig",
    "LinkConfigError",
    "LinkCounters",
    "LinkError",
    "LinkOpenError",
    "LinkOverrides",
    "LinkQuery",
    "OperatorConfig",
    "OperatorLink",
    "Range",
    "RobotFeed",
    "RobotKeys",
    "RobotLink",
    "RobotView",
]
