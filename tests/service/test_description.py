"""Robot descriptions: the shipped ones load; broken ones name file, key and what is allowed."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pytest

from firmware_host.description.load import (
    load_description,
    parse_description,
    shipped_description_path,
)
from firmware_host.description.reader import ConfigError

HEXAPOD = shipped_description_path("hexapod").read_text()
QUADRUPED = shipped_description_path("quadruped").read_text()


def test_shipped_descriptions_load() -> None:
    hexapod = parse_description(HEXAPOD, "hexapod.toml")
    assert hexapod.robot_id == "hexapod" and len(hexapod.joints) == 18
    assert sorted(j.device_id for j in hexapod.joints) == list(range(1, 19))
    assert len(hexapod.buses) == 3 and all(b.type == "lx224" for b in hexapod.buses)
    quadruped = parse_description(QUADRUPED, "quadruped.toml")
    assert quadruped.robot_id == "quadruped" and len(quadruped.buses) == 4
    thighs = [j for j in quadruped.joints if j.role == "thigh"]
    knees = [j for j in quadruped.joints if j.role == "knee"]
    assert {(j.lower, j.upper, j.neutral) for j in thighs} == {(-1.0, 3.5, 1.2)}
    assert {(j.lower, j.upper, j.neutral) for j in knees} == {(-2.6, -0.6, -2.0)}


def test_unknown_robot_lists_the_shipped_ones() -> None:
    with pytest.raises(ValueError, match="shipped: hexapod, quadruped"):
        shipped_description_path("biped")


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read the file"):
        load_description(tmp_path / "nope.toml")


def _first(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BROKEN = [
    # (edit of the hexapod text, key the error must name, words it must contain)
    (lambda t: t + "\n[[", "", "not valid TOML"),
    (lambda t: _first(t, 'id = "hexapod"', 'id = "hexa pod"'), "robot.id", "letters, digits"),
    (
        lambda t: _first(t, 'kind = "hexapod"', 'kind = "snake"'),
        "robot.kind",
        "not one of: hexapod, quadruped",
    ),
    (lambda t: _first(t, "rate_hz = 50.0", "rate_hz = 0"), "robot.rate_hz", "outside"),
    (
        lambda t: _first(t, "rate_hz = 50.0", 'rate_hz = "fast"'),
        "robot.rate_hz",
        "expected a number",
    ),
    (lambda t: _first(t, "[robot]\n", "[robot]\nspeeed = 3\n"), "robot.speeed", "unknown key"),
    (
        lambda t: _first(t, 'leg = "FL"', 'leg = "XL"'),
        "joints[0].leg",
        "not one of: FL, ML, RL, FR, MR, RR",
    ),
    (
        lambda t: _first(t, 'role = "thigh"', 'role = "elbow"'),
        "joints[0].role",
        "not one of: hip, thigh, knee, ankle",
    ),
    (
        lambda t: _first(t, 'bus = "bus0"', 'bus = "bus9"'),
        "joints[0].bus",
        "not one of: bus0, bus1, bus2",
    ),
    (lambda t: _first(t, "id = 2\n", "id = 1\n"), "buses.bus0", "device id 1 is used twice"),
    (lambda t: _first(t, "lower = -0.8", "lower = 0.9"), "joints[0].upper", "greater than lower"),
    (lambda t: _first(t, "neutral = 0.0", "neutral = 1.0"), "joints[0].neutral", "outside"),
    (
        lambda t: _first(t, "direction = 1\n", "direction = 2\n"),
        "joints[0].direction",
        "not one of: 1, -1",
    ),
    (lambda t: _first(t, "max_speed = 5.8", "max_speed = nan"), "joints[0].max_speed", "finite"),
    (
        lambda t: _first(t, 'type = "lx224"', 'type = "rs485"'),
        "buses.bus0.type",
        "not one of: lx224, mit_can",
    ),
    (
        lambda t: _first(t, 'protocol = "witmotion"', 'protocol = "mpu"'),
        "imu.protocol",
        "not one of: witmotion, bno08x-rvc",
    ),
    (
        lambda t: _first(t, "mounting = [0.0, 0.0, 0.0]", "mounting = [0.0]"),
        "imu.mounting",
        "list of 3",
    ),
    (
        lambda t: _first(t, 'estop_action = "hold"', 'estop_action = "run"'),
        "faults.estop_action",
        "not one of: hold, unload",
    ),
    (lambda t: _first(t, "priority = 80", "priority = 120"), "realtime.priority", "outside"),
    (
        lambda t: re.sub(r'\[\[joints\]\]\nname = "FL_thigh".*?\n\n', "", t, count=1, flags=re.S),
        "joints",
        "leg 'FL' has no joint with role 'thigh'",
    ),
]


@pytest.mark.parametrize(("edit", "key", "words"), BROKEN, ids=[b[1] or "toml" for b in BROKEN])
def test_broken_description_names_key_and_allowed_values(
    edit: Callable[[str], str], key: str, words: str
) -> None:
    with pytest.raises(ConfigError) as info:
        parse_description(edit(HEXAPOD), "my_robot.toml")
    message = str(info.value)
    assert message.startswith("my_robot.toml: ")
    assert info.value.key == key
    assert words in message


def test_quadruped_specific_fields_are_checked() -> None:
    broken = _first(QUADRUPED, 'motor_model = "Table-VIII"', 'motor_model = "AK99"')
    with pytest.raises(ConfigError, match=r"joints\[0\]\.motor_model.*AK80-6, AK80-9"):
        parse_description(broken, "q.toml")
    broken = _first(QUADRUPED, "reply_length = 8", "reply_length = 7")
    with pytest.raises(ConfigError, match="7 is not one of: 6, 8"):
        parse_description(broken, "q.toml")
