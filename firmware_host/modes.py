"""The service's mode machine (issue 5): an Enum plus a transition table.

::

    init ──ready──▶ standup ──ramp_done──▶ stand ──walk──▶ walk
                                            ▲  │            │ stop
                                 stopped ───┘  │rest        ▼
                                   stopping ◀──┼────────── (walk)
                                               ▼
                    unloaded ◀──ramp_done── rest ──stand──▶ standup
                        │ stand
                        ▼
                      init

    any mode ──estop──▶ estop ──clear──▶ init     (only ``clear`` leaves estop)

``init`` reads every joint's position with nothing armed; once all are known, every bus
type is armed on one step between two ticks (MIT motors' enable sequence, LX-224HV torque
on) and ``ready`` follows; ``standup`` ramps from those positions to the stand pose;
``stopping`` lets the controller bring amplitudes to zero smoothly; ``rest`` ramps to
the rest pose, then the joints are unloaded.
"""

from __future__ import annotations

import enum


class Mode(enum.Enum):
    INIT = "init"
    STANDUP = "standup"
    STAND = "stand"
    WALK = "walk"
    STOPPING = "stopping"
    REST = "rest"
    UNLOADED = "unloaded"
    ESTOP = "estop"


class Event(enum.Enum):
    # operator commands
    STAND = "stand"
    WALK = "walk"
    STOP = "stop"
    REST = "rest"
    ESTOP = "estop"
    CLEAR = "clear"
    # raised by the service itself
    READY = "ready"  # every joint position has been read
    RAMP_DONE = "ramp_done"  # a stand-up or rest ramp has reached its pose
    STOPPED = "stopped"  # the controller's amplitudes have settled at zero


TRANSITIONS: dict[tuple[Mode, Event], Mode] = {
    (Mode.INIT, Event.READY): Mode.STANDUP,
    (Mode.STANDUP, Event.RAMP_DONE): Mode.STAND,
    (Mode.STAND, Event.WALK): Mode.WALK,
    (Mode.STAND, Event.STAND): Mode.STAND,
    (Mode.STAND, Event.STOP): Mode.STAND,
    (Mode.STAND, Event.REST): Mode.REST,
    (Mode.WALK, Event.WALK): Mode.WALK,
    (Mode.WALK, Event.STOP): Mode.STOPPING,
    (Mode.WALK, Event.STAND): Mode.STOPPING,
    (Mode.WALK, Event.REST): Mode.STOPPING,
    (Mode.STOPPING, Event.STOPPED): Mode.STAND,
    (Mode.STOPPING, Event.STOP): Mode.STOPPING,
    (Mode.STOPPING, Event.STAND): Mode.STOPPING,
    (Mode.STOPPING, Event.WALK): Mode.WALK,
    (Mode.REST, Event.RAMP_DONE): Mode.UNLOADED,
    (Mode.REST, Event.REST): Mode.REST,
    (Mode.REST, Event.STAND): Mode.STANDUP,
    (Mode.UNLOADED, Event.STAND): Mode.INIT,
    (Mode.UNLOADED, Event.REST): Mode.UNLOADED,
    (Mode.ESTOP, Event.CLEAR): Mode.INIT,
}
for _mode in Mode:
    TRANSITIONS[(_mode, Event.ESTOP)] = Mode.ESTOP

# Modes in which the joints are powered and commanded.
DRIVEN_MODES = frozenset({Mode.STANDUP, Mode.STAND, Mode.WALK, Mode.STOPPING, Mode.REST})


class ModeError(ValueError):
    """An event the current mode does not accept; the message says what would be accepted."""


def next_mode(mode: Mode, event: Event) -> Mode:
    """The mode after ``event`` in ``mode``; raises :class:`ModeError` if it is not allowed."""
    try:
        return TRANSITIONS[(mode, event)]
    except KeyError:
        accepted = sorted(e.value for (m, e) in TRANSITIONS if m is mode and e in _COMMANDS)
        raise ModeError(
            f"'{event.value}' is not allowed in mode '{mode.value}'"
            f"; allowed here: {', '.join(accepted)}"
        ) from None


_COMMANDS = frozenset({Event.STAND, Event.WALK, Event.STOP, Event.REST, Event.ESTOP, Event.CLEAR})
