"""What the description loader accepts, the drivers build (issue 11 items 7 and 10)."""

from __future__ import annotations

import re

import can
import pytest

from controllers.layout import POSITIONS, ROLES, SIDES
from drivers.lx224.wire import MAX_SERVO_ID
from drivers.mit_can import MitCanDriver
from drivers.mit_can.models import MAX_CAN_ID, MIN_CAN_ID
from firmware_host.buses import motor_joint, servo_joint
from firmware_host.description.load import parse_description, shipped_description_path
from firmware_host.description.reader import ConfigError

HEXAPOD = shipped_description_path("hexapod").read_text()
QUADRUPED = shipped_description_path("quadruped").read_text()
FIRST_MODEL = 'motor_model = "Table-VIII"'


def _first(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _allowed(text: str, old: str, bad: str) -> list[str]:
    """The values the loader lists as allowed when ``old`` is replaced by ``bad``."""
    with pytest.raises(ConfigError) as info:
        parse_description(_first(text, old, bad), "q.toml")
    return str(info.value).split("is not one of: ")[1].split(", ")


def test_every_motor_model_the_loader_accepts_is_built_by_the_driver() -> None:
    models = _allowed(QUADRUPED, FIRST_MODEL, 'motor_model = "nope"')
    assert len(models) >= 5
    for model in models:
        text = re.sub(r'motor_model = "[^"]*"', f'motor_model = "{model}"', QUADRUPED)
        # Gains every model's range takes (each model bounds kp and kd itself).
        text = re.sub(r"^kp = .*$", "kp = 50.0", text, flags=re.MULTILINE)
        text = re.sub(r"^kd = .*$", "kd = 1.0", text, flags=re.MULTILINE)
        description = parse_description(text, "q.toml")
        assert {j.motor_model for j in description.joints} == {model}
        for bus in description.buses:
            joints = description.joints_on(bus.name)
            with can.Bus(interface="virtual", channel=f"models-{model}-{bus.name}") as can_bus:
                driver = MitCanDriver(can_bus, [motor_joint(j) for j in joints], name=bus.name)
            assert {j.model for j in driver.joints} == {model}


def test_every_servo_joint_the_loader_accepts_is_built_by_the_driver() -> None:
    description = parse_description(HEXAPOD, "h.toml")
    assert [servo_joint(j).name for j in description.joints] == [
        j.name for j in description.joints
    ]


def test_roles_sides_and_positions_are_the_layouts() -> None:
    assert _allowed(HEXAPOD, 'role = "thigh"', 'role = "elbow"') == list(ROLES)
    assert _allowed(HEXAPOD, 'side = "left"', 'side = "up"') == list(SIDES)
    assert _allowed(HEXAPOD, 'position = "front"', 'position = "top"') == list(POSITIONS)


@pytest.mark.parametrize(
    ("text", "lo", "hi"),
    [(HEXAPOD, 0, MAX_SERVO_ID), (QUADRUPED, MIN_CAN_ID, MAX_CAN_ID)],
    ids=["lx224", "mit_can"],
)
def test_device_id_limits_are_the_drivers(text: str, lo: int, hi: int) -> None:
    for good in (lo, hi):
        parse_description(_first(text, "id = 1\n", f"id = {good}\n"), "r.toml")
    for bad in (lo - 1, hi + 1):
        allowed = rf"joints\[0\]\.id: {bad} is outside .*\[{lo}, {hi}\]"
        with pytest.raises(ConfigError, match=allowed):
            parse_description(_first(text, "id = 1\n", f"id = {bad}\n"), "r.toml")


def test_the_silence_rule_is_in_seconds() -> None:
    assert parse_description(QUADRUPED, "q.toml").faults.silent_seconds_to_estop == 0.1
    assert parse_description(HEXAPOD, "h.toml").faults.silent_seconds_to_estop == 0.2
    text = _first(QUADRUPED, "silent_seconds_to_estop = 0.1", "silent_seconds_to_estop = 0")
    with pytest.raises(ConfigError, match=r"faults\.silent_seconds_to_estop: 0 is outside"):
        parse_description(text, "q.toml")


def test_the_old_tick_count_key_names_the_new_one() -> None:
    text = _first(QUADRUPED, "silent_seconds_to_estop = 0.1", "silent_ticks_to_estop = 25")
    with pytest.raises(ConfigError) as info:
        parse_description(text, "old.toml")
    assert info.value.key == "faults.silent_ticks_to_estop"
    assert str(info.value) == (
        "old.toml: faults.silent_ticks_to_estop: replaced by silent_seconds_to_estop "
        "(seconds, the same for every bus type); 25 ticks at 250 Hz is "
        "silent_seconds_to_estop = 0.1"
    )
