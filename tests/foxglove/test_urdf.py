"""``gaitd urdf``: the URDF holds every described joint with its limits, the description's
geometry, and the kinematics of the simulated body (issue 14).

The URDF text is read back with ``xml.etree`` and checked strictly (no URDF library is
on the package index here: yourdfpy is not, urchin pulls a renderer), and its own
origins, rpy angles and axes are composed into foot positions that must be where the
kinematic plant (:func:`sim_stub.plant.foot_position`) and so the twin put the feet.
"""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drivers.mit_can.models import MODELS
from firmware_host.description.kinematics import leg_geometries
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import RobotDescription
from firmware_host.description.urdf import urdf_xml
from sim_stub.geometry import Body
from sim_stub.plant import foot_position

ROBOTS = ("hexapod", "quadruped")


def shipped(robot: str) -> RobotDescription:
    return load_description(shipped_description_path(robot))


def parse(text: str) -> ET.Element:
    root = ET.fromstring(text)
    assert root.tag == "robot"
    return root


def numbers(element: ET.Element, attribute: str, default: str = "0 0 0") -> np.ndarray:
    return np.array([float(v) for v in element.get(attribute, default).split()])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: Rz(yaw)·Ry(pitch)·Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def about(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def link_positions(root: ET.Element, angles: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's origin in base_link for joint ``angles`` [rad], from the URDF alone."""
    joints = {j.find("child").get("link"): j for j in root.iter("joint")}  # type: ignore[union-attr]
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {"base_link": (np.eye(3), np.zeros(3))}

    def pose(link: str) -> tuple[np.ndarray, np.ndarray]:
        if link not in poses:
            joint = joints[link]
            rotation, position = pose(joint.find("parent").get("link"))  # type: ignore[union-attr,arg-type]
            origin = joint.find("origin")
            assert origin is not None
            turn = rpy_matrix(*numbers(origin, "rpy"))
            if joint.get("type") == "revolute":
                axis = numbers(joint.find("axis"), "xyz")  # type: ignore[arg-type]
                turn = turn @ about(axis, angles[joint.get("name")])  # type: ignore[index]
            poses[link] = (rotation @ turn, position + rotation @ numbers(origin, "xyz"))
        return poses[link]

    return {link: pose(link)[1] for link in [*joints, "base_link"]}


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_described_joint_is_a_revolute_joint_with_its_limits(robot: str) -> None:
    description = shipped(robot)
    root = parse(urdf_xml(description))
    revolute = {j.get("name"): j for j in root.iter("joint") if j.get("type") == "revolute"}
    assert set(revolute) == {j.name for j in description.joints}
    for joint in description.joints:
        limit = revolute[joint.name].find("limit")
        assert limit is not None, joint.name
        assert float(limit.get("lower", "nan")) == pytest.approx(joint.lower, abs=1e-9)
        assert float(limit.get("upper", "nan")) == pytest.approx(joint.upper, abs=1e-9)
        assert float(limit.get("velocity", "nan")) == pytest.approx(joint.max_speed)
        torque = (MODELS[joint.motor_model].t_max if robot == "quadruped"
                  else description.servo.stall_torque)  # type: ignore[union-attr]
        assert float(limit.get("effort", "nan")) == pytest.approx(torque)
        axis = numbers(revolute[joint.name].find("axis"), "xyz")  # type: ignore[arg-type]
        assert np.linalg.norm(axis) == pytest.approx(1.0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_links_form_one_tree_rooted_at_base_link(robot: str) -> None:
    root = parse(urdf_xml(shipped(robot)))
    links = [link.get("name") for link in root.iter("link")]
    assert len(links) == len(set(links)) and "base_link" in links
    children = [j.find("child").get("link") for j in root.iter("joint")]  # type: ignore[union-attr]
    parents = [j.find("parent").get("link") for j in root.iter("joint")]  # type: ignore[union-attr]
    assert sorted(children) == sorted(set(links) - {"base_link"})  # one parent each
    assert set(parents) <= set(links)
    for link in root.iter("link"):
        visual = link.find("visual")
        assert visual is not None and visual.find("geometry") is not None, link.get("name")
        assert link.find("collision") is not None


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_feet_are_where_the_simulated_body_puts_them(robot: str) -> None:
    description = shipped(robot)
    root = parse(urdf_xml(description))
    legs = leg_geometries(description)
    rng = np.random.default_rng(14)
    for _ in range(40):
        # The plant holds the quadruped's hip abduction at neutral; so does this.
        q = np.array([j.neutral if j.role == "hip" else rng.uniform(j.lower, j.upper)
                      for j in description.joints])
        where = link_positions(root, {j.name: q[i] for i, j in enumerate(description.joints)})
        for leg in legs:
            np.testing.assert_allclose(where[f"{leg.name}_foot"], foot_position(leg, q),
                                       atol=1e-9, err_msg=leg.name)


def test_the_geometry_is_the_descriptions_own() -> None:
    base = shipped("quadruped")
    longer = replace(base, body=Body(segments=(0.5, 0.4), hip=(0.6, 0.25), foot_radius=0.04,
                                     trunk=(1.3, 0.4, 0.15), mass=60.0))
    root = parse(urdf_xml(longer))
    lengths = {link.get("name"): float(cyl.get("length", "nan"))
               for link in root.iter("link") for cyl in link.iter("cylinder")}
    assert lengths["FL_thigh_link"] == pytest.approx(0.5)
    assert lengths["FL_shank_link"] == pytest.approx(0.4)
    feet = {link.get("name"): float(sphere.get("radius", "nan"))
            for link in root.iter("link") for sphere in link.iter("sphere")}
    assert all(feet[f"{leg.name}_foot"] == pytest.approx(0.04) for leg in longer.legs)
    box = next(root.iter("box"))
    assert numbers(box, "size").tolist() == [1.3, 0.4, 0.15]
    neutral = {j.name: j.neutral for j in longer.joints}
    where = link_positions(root, neutral)
    np.testing.assert_allclose(where["FL_hip_link"], [0.6, 0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(where["RR_hip_link"], [-0.6, -0.25, 0.0], atol=1e-12)


def gaitd(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "firmware_host.cli", *argv],
                          capture_output=True, text=True, timeout=60, check=False)


def test_gaitd_urdf_writes_the_file(tmp_path: Path) -> None:
    out = tmp_path / "robot.urdf"
    done = gaitd("urdf", "--config", str(shipped_description_path("quadruped")), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert out.read_text() == urdf_xml(shipped("quadruped"))
    printed = gaitd("urdf", "--robot", "hexapod")
    assert printed.returncode == 0 and parse(printed.stdout).get("name") == "hexapod"


def test_gaitd_urdf_of_a_bad_description_says_why_and_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(shipped_description_path("hexapod").read_text()
                   .replace('kind = "hexapod"', 'kind = "octopod"'))
    out = tmp_path / "robot.urdf"
    done = gaitd("urdf", "--config", str(bad), "-o", str(out))
    assert done.returncode == 2
    assert "bad.toml" in done.stderr and "kind" in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()
    unwritable = gaitd("urdf", "-o", str(tmp_path / "no" / "such" / "dir.urdf"))
    assert unwritable.returncode == 2 and "cannot write" in unwritable.stderr
