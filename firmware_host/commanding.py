"""Operator commands applied to the service's state (docs/design.md §2 step 2, issue 6 verbs).

The link layer has already checked a command's syntax (known verb, known fields, types,
ranges); this module decides what it means in the current mode and applies it, or refuses
it with a reason and changes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

from controllers.locomotion import GaitCommand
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


class CommandRefusedError(ValueError):
    """The command is valid but not now; the message says why and what would work."""


def apply_command(
    mode: Mode, command: GaitCommand, verb: str, args: Mapping[str, object]
) -> tuple[Mode, GaitCommand]:
    """Return the mode and the operator's command after ``verb``: ``command`` itself when no
    setting changed, else a new one (validated: ValueError if the controller would refuse
    it). Raise :class:`CommandRefusedError` if ``verb`` is not allowed now.

    Settings (gait, speed, amplitude, heading) may change in any mode but ``estop``; a
    ``walk`` may carry settings too, applied only if the walk itself is allowed.
    """
    if verb in ("status", "renew"):  # renew: the link extends the walking lease on ACK
        return mode, command
    if mode is Mode.ESTOP and verb not in ("clear", "estop"):
        raise CommandRefusedError(f"'{verb}' is not allowed in mode 'estop'; send 'clear' first")
    if verb in SETTING_VERBS:
        return mode, _with_settings(command, args)
    try:
        event = MODE_VERBS[verb]
    except KeyError:
        raise CommandRefusedError(f"unknown verb {verb!r}") from None
    try:
        mode = next_mode(mode, event)
    except ModeError as err:
        raise CommandRefusedError(str(err)) from None
    return mode, _with_settings(command, args)


def _with_settings(command: GaitCommand, args: Mapping[str, object]) -> GaitCommand:
    settings = {k: v for k, v in args.items() if k in SETTING_VERBS}
    return replace(command, **settings) if settings else command  # type: ignore[arg-type]
