"""Operator commands applied to the service's state (docs/design.md §2 step 2, issue 6 verbs).

The link layer has already checked a command's syntax (known verb, known fields, types,
ranges); this module decides what it means in the current mode and applies it, or refuses
it with a reason and changes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from firmware_host.modes import Event, Mode, ModeError, next_mode

MODE_VERBS: dict[str, Event] = {
    "stand": Event.STAND,
    "walk": Event.WALK,
    "stop": Event.STOP,
    "rest": Event.REST,
    "estop": Event.ESTOP,
    "clear": Event.CLEAR,
}
SETTING_VERBS = ("gait", "speed", "amplitude", "heading")


@dataclass(frozen=True)
class Intent:
    """What the operator asks for; the controller command is derived from it each tick."""

    gait: str
    speed: float = 1.0  # frequency scale
    amplitude: float = 1.0  # amplitude scale
    heading: float = 0.0  # reference heading [rad]

    def as_dict(self) -> dict[str, object]:
        return {
            "gait": self.gait,
            "speed": self.speed,
            "amplitude": self.amplitude,
            "heading": self.heading,
        }


class CommandRefusedError(ValueError):
    """The command is valid but not now; the message says why and what would work."""


def apply_command(
    mode: Mode, intent: Intent, verb: str, args: Mapping[str, object]
) -> tuple[Mode, Intent]:
    """Return the mode and intent after ``verb``; raise :class:`CommandRefusedError` otherwise.

    Settings (gait, speed, amplitude, heading) may change in any mode but ``estop``; a
    ``walk`` may carry settings too, applied only if the walk itself is allowed.
    """
    if verb in ("status", "renew"):  # renew: the link extends the walking lease on ACK
        return mode, intent
    if mode is Mode.ESTOP and verb not in ("clear", "estop"):
        raise CommandRefusedError(f"'{verb}' is not allowed in mode 'estop'; send 'clear' first")
    settings = {k: v for k, v in args.items() if k in SETTING_VERBS}
    new_intent = replace(intent, **settings) if settings else intent  # type: ignore[arg-type]
    if verb in SETTING_VERBS:
        return mode, new_intent
    try:
        event = MODE_VERBS[verb]
    except KeyError:
        raise CommandRefusedError(f"unknown verb {verb!r}") from None
    try:
        return next_mode(mode, event), new_intent
    except ModeError as err:
        raise CommandRefusedError(str(err)) from None
