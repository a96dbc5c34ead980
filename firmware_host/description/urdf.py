"""The URDF of a robot description (issue 14): ``gaitd urdf`` writes it, ``gaitd foxglove``
serves it on ``/robot_description`` for Foxglove's 3D panel.

Built from :func:`firmware_host.description.kinematics.build_chain`: a link per leg
segment with the description's lengths (a cylinder along the segment, the foot a sphere
of the foot radius, the trunk a box or, for the hexapod's plate, a disc), a revolute
joint per joint of the description with its limits [rad], its speed limit [rad/s] and its
actuator's torque [N·m], and a fixed joint per foot. The joint names are the
description's, so ``/joint_states`` and ``/tick`` name the same joints; the links are the
frames of ``/tf``. No inertias: the URDF is for drawing the robot (the physics twin has
its own model, docs/twin.md).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from firmware_host.description.kinematics import (
    Box,
    Capsule,
    Chain,
    ChainJoint,
    ChainLink,
    Disc,
    Shape,
    Sphere,
    Vector,
    axis_rotation,
    build_chain,
    rpy_of,
)
from firmware_host.description.model import RobotDescription

_COLOUR = {"trunk": ".3 .35 .45 1", "leg": ".75 .75 .78 1", "foot": ".15 .15 .15 1"}


def urdf_xml(description: RobotDescription) -> str:
    """The URDF document of ``description`` (module docstring), as text."""
    return chain_urdf(build_chain(description))


def chain_urdf(chain: Chain) -> str:
    root = ET.Element("robot", name=chain.robot_id)
    for name, rgba in _COLOUR.items():
        ET.SubElement(ET.SubElement(root, "material", name=name), "color", rgba=rgba)
    for link in chain.links:
        _link(root, link)
    for joint in chain.joints:
        _joint(root, joint)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _f(*values: float) -> str:
    return " ".join(f"{v:.12g}" for v in values)


def _link(root: ET.Element, link: ChainLink) -> None:
    element = ET.SubElement(root, "link", name=link.name)
    material = "trunk" if link.name == "base_link" else \
        "foot" if link.name.endswith("_foot") else "leg"
    for shape in link.shapes:
        for kind in ("visual", "collision"):
            part = ET.SubElement(element, kind)
            xyz, rpy, geometry = _placed(shape)
            ET.SubElement(part, "origin", xyz=_f(*xyz), rpy=_f(*rpy))
            part.append(geometry)
            if kind == "visual":
                ET.SubElement(part, "material", name=material)


def _placed(shape: Shape) -> tuple[Vector, Vector, ET.Element]:
    """Origin, orientation and ``<geometry>`` of a shape (a URDF cylinder lies along its
    own z axis, centred on its origin)."""
    geometry = ET.Element("geometry")
    zero = (0.0, 0.0, 0.0)
    if isinstance(shape, Capsule):
        start, end = np.asarray(shape.start, float), np.asarray(shape.end, float)
        span = end - start
        length = float(np.linalg.norm(span))
        ET.SubElement(geometry, "cylinder", radius=_f(shape.radius), length=_f(length))
        mid = (start + end) / 2
        return (float(mid[0]), float(mid[1]), float(mid[2])), _z_onto(span / length), geometry
    if isinstance(shape, Sphere):
        ET.SubElement(geometry, "sphere", radius=_f(shape.radius))
        return shape.centre, zero, geometry
    if isinstance(shape, Box):
        ET.SubElement(geometry, "box", size=_f(*shape.size))
        return zero, zero, geometry
    assert isinstance(shape, Disc)
    ET.SubElement(geometry, "cylinder", radius=_f(shape.radius), length=_f(shape.thickness))
    return zero, zero, geometry


def _z_onto(direction: np.ndarray) -> Vector:
    """URDF rpy of a rotation taking the z axis onto the unit vector ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    sin, cos = float(np.linalg.norm(axis)), float(np.dot(z, direction))
    if sin < 1e-12:
        return (0.0, 0.0, 0.0) if cos > 0 else (math.pi, 0.0, 0.0)
    return rpy_of(axis_rotation(tuple(axis / sin), math.atan2(sin, cos)))


def _joint(root: ET.Element, joint: ChainJoint) -> None:
    kind = "fixed" if joint.axis is None else "revolute"
    element = ET.SubElement(root, "joint", name=joint.name, type=kind)
    ET.SubElement(element, "parent", link=joint.parent)
    ET.SubElement(element, "child", link=joint.child)
    ET.SubElement(element, "origin", xyz=_f(*joint.origin), rpy=_f(*rpy_of(joint.turn)))
    if joint.axis is not None:
        ET.SubElement(element, "axis", xyz=_f(*joint.axis))
        ET.SubElement(element, "limit", lower=_f(joint.lower), upper=_f(joint.upper),
                      effort=_f(joint.effort), velocity=_f(joint.velocity))
