"""The twin is built from the robot description (issue 12): geometry, trunk, actuators."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from calibration.episode import SHIPPED_FEEDBACK, layout_of, shipped_gaits, twin_of
from controllers.gaits import gaits_for
from controllers.locomotion import FeedbackGains
from firmware_host.app import layout_of as described_layout
from firmware_host.description.load import parse_description, shipped_description_path
from firmware_host.description.reader import ConfigError
from firmware_host.simulation import world_spec
from sim_stub.geometry import HEXAPOD_SERVO, QUADRUPED_PD, SHIPPED_BODIES
from sim_stub.twin.plant import TwinPlant
from sim_stub.world import _plant

HEXAPOD = shipped_description_path("hexapod").read_text()
QUADRUPED = shipped_description_path("quadruped").read_text()


def _twin_plant(text: str) -> TwinPlant:
    description = parse_description(text, "my_robot.toml")
    spec = world_spec(description, plant="mujoco")
    plant = _plant(spec, spec.n_joints)
    assert isinstance(plant, TwinPlant)
    return plant


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_the_named_robot_is_the_shipped_description(robot: str) -> None:
    """`gaitd tune --robot` and `bench paper` build the twin from sim_stub's shipped bodies;
    they must be the description's, to the last number and the last generated MJCF line."""
    text = HEXAPOD if robot == "hexapod" else QUADRUPED
    description = parse_description(text, f"{robot}.toml")
    assert description.body == SHIPPED_BODIES[robot]
    if robot == "hexapod":
        assert description.servo == HEXAPOD_SERVO
    else:
        mit = [j for j in description.joints if j.role != "hip"]
        assert {(j.kp, j.kd) for j in mit} == {(QUADRUPED_PD.kp, QUADRUPED_PD.kd)}
    named = twin_of(robot, layout_of(robot))  # type: ignore[arg-type]
    assert _twin_plant(text).twin.xml == named.xml


def test_the_twin_takes_the_described_geometry_and_mass() -> None:
    text = _edit(QUADRUPED, "segments = [0.35, 0.35]", "segments = [0.30, 0.30]")
    text = _edit(text, "mass = 50.0", "mass = 30.0")
    twin = _twin_plant(text).twin
    shipped = twin_of("quadruped", layout_of("quadruped"))
    assert twin.model.body_subtreemass[twin.model.body("trunk").id] == pytest.approx(30.0)
    # the trunk stands lower by the shorter legs: 2 × 0.05 m × cos 0.6
    drop = shipped.stand_height - twin.stand_height
    assert drop == pytest.approx(0.1 * np.cos(0.6), abs=0.005)


def test_the_twin_drives_each_joint_with_its_described_gains() -> None:
    """Regression: the twin used a private kp 2000 whatever the description said."""
    text = QUADRUPED.replace("kp = 2000.0\nkd = 35.0", "kp = 800.0\nkd = 12.0")
    twin = _twin_plant(text).twin
    m = twin.model
    assert m.nactuator == 8
    for a in range(m.nactuator):  # a pid actuator's bias is −kp·q − kd·q̇
        assert (m.actuator_biasprm[a, 1], m.actuator_biasprm[a, 2]) == (-800.0, -12.0)
        assert m.actuator_forcerange[a, 1] == pytest.approx(210.0)  # the Table-VIII motor
    servo = _edit(HEXAPOD, "stall_torque = 1.96", "stall_torque = 1.2")
    assert _twin_plant(servo).twin.xml.count('nominal="11.1 1.2 5.8"') == 18


def test_the_quadruped_stands_on_its_described_motors() -> None:
    """The shipped joints carry 50 kg: four legs stand with the knees within 0.03 rad."""
    plant = _twin_plant(QUADRUPED)
    layout = described_layout(parse_description(QUADRUPED))
    q = layout.joint_array("neutral")
    for _ in range(150):
        state = plant.step(0.01, q)
    knees = [i for i, j in enumerate(layout.joints) if j.role == "knee"]
    assert np.abs(plant.joint_positions[knees] - q[knees]).max() < 0.03
    assert state.z > 0.95 * plant.twin.stand_height and not plant.fell


@pytest.mark.parametrize(("edit", "key", "words"), [
    (lambda t: _edit(t, "segments = [0.35, 0.35]", "segments = [0.35]"),
     "geometry.segments", "expected a list of 2 finite numbers"),
    (lambda t: _edit(t, "segments = [0.35, 0.35]", "segments = [0.35, -0.1]"),
     "geometry.segments", "segment 1 is -0.1 m; allowed 0.005–5 m"),
    (lambda t: _edit(t, "hip = [0.45, 0.20]", "hip = [0.45, 0.0]"),
     "geometry.hip", "y = 0.0 m; allowed 0.01–5 m"),
    (lambda t: _edit(t, "foot_radius = 0.03", "foot_radius = 0.03\nankle = 0.1"),
     "geometry.ankle", "unknown key"),
    (lambda t: _edit(t, "mass = 50.0", "mass = 0.0"), "trunk.mass", "outside the allowed range"),
    (lambda t: t.replace("[trunk]\nsize = [1.0, 0.3, 0.12]  # [m]\nmass = 50.0", ""),
     "trunk", "required key is missing"),
    (lambda t: t + "\n[actuator]\nvoltage = 11.1\n", "actuator",
     "an MIT joint's actuator is its motor_model, kp and kd"),
    (lambda t: _edit(t, 'motor_model = "Table-VIII"\nkp = 2000.0',
                     'motor_model = "AK80-9"\nkp = 2000.0'),
     "joints[0].kp", "outside the allowed range [0.0, 500.0]"),
])
def test_a_broken_body_names_the_key_and_changes_nothing(edit, key, words) -> None:  # type: ignore[no-untyped-def]
    before = QUADRUPED
    with pytest.raises(ConfigError) as info:
        parse_description(edit(QUADRUPED), "my_robot.toml")
    assert info.value.key == key, str(info.value)
    assert words in str(info.value)
    assert before == QUADRUPED and parse_description(QUADRUPED).body == SHIPPED_BODIES["quadruped"]


def test_a_hexapod_servo_table_is_checked() -> None:
    broken = _edit(HEXAPOD, "no_load_speed = 5.8", "no_load_speed = -1.0")
    with pytest.raises(ConfigError, match=re.escape("actuator.no_load_speed")):
        parse_description(broken, "h.toml")
    broken = _edit(HEXAPOD, "hip_radius = 0.12", "hip_radius = 0.2")
    with pytest.raises(ConfigError, match="smaller than the hip circle"):
        parse_description(broken, "h.toml")


def test_without_body_tables_a_description_gets_the_papers_robot() -> None:
    bare = re.sub(r"\[geometry\].*?\n\[\[legs\]\]", "[[legs]]", QUADRUPED, count=1, flags=re.S)
    assert "[geometry]" not in bare and "[trunk]" not in bare
    assert parse_description(bare).body == SHIPPED_BODIES["quadruped"]
    model = _twin_plant(bare).twin.model
    assert model.body_subtreemass[model.body("trunk").id] == pytest.approx(50.0)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "FL_knee") >= 0


def test_the_experiments_use_the_shipped_descriptions_feedback_gains() -> None:
    """`gaitd bench paper` and `gaitd tune` name the robot; the RG-CPG gains they walk with
    are the shipped quadruped description's [feedback] tables (the presets' where it has
    none), exactly as the service builds its controller."""
    description = parse_description(QUADRUPED)
    described = {gait: FeedbackGains(g.kp, g.kr, g.ky) for gait, g in description.feedback}
    assert described == SHIPPED_FEEDBACK["quadruped"]
    presets = gaits_for(layout_of("quadruped"))
    for name, preset in shipped_gaits("quadruped").items():
        assert preset.gains == described.get(name, presets[name].gains), name
