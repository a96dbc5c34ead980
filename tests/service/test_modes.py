"""The mode machine: the issue's sequence works, estop is sticky, refusals explain."""

from __future__ import annotations

import pytest

from firmware_host.modes import TRANSITIONS, Event, Mode, ModeError, next_mode


def test_full_life_cycle_follows_the_issue() -> None:
    path = [
        (Event.READY, Mode.STANDUP),
        (Event.RAMP_DONE, Mode.STAND),
        (Event.WALK, Mode.WALK),
        (Event.STOP, Mode.STOPPING),
        (Event.STOPPED, Mode.STAND),
        (Event.REST, Mode.REST),
        (Event.RAMP_DONE, Mode.UNLOADED),
    ]
    mode = Mode.INIT
    for event, expected in path:
        mode = next_mode(mode, event)
        assert mode is expected


@pytest.mark.parametrize("mode", list(Mode))
def test_estop_is_reachable_from_every_mode(mode: Mode) -> None:
    assert next_mode(mode, Event.ESTOP) is Mode.ESTOP


@pytest.mark.parametrize("event", [e for e in Event if e not in (Event.CLEAR, Event.ESTOP)])
def test_only_clear_leaves_estop(event: Event) -> None:
    with pytest.raises(ModeError, match=r"not allowed in mode 'estop'.*allowed here: clear, estop"):
        next_mode(Mode.ESTOP, event)
    assert next_mode(Mode.ESTOP, Event.CLEAR) is Mode.INIT


def test_walking_needs_a_stand_first() -> None:
    for mode in (Mode.INIT, Mode.STANDUP, Mode.REST, Mode.UNLOADED):
        with pytest.raises(ModeError):
            next_mode(mode, Event.WALK)


def test_every_mode_is_reachable() -> None:
    assert set(TRANSITIONS.values()) == set(Mode)
