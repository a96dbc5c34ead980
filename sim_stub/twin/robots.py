"""MJCF bodies and actuators of the two twins, built from the leg geometry.

Both robots are assembled in their neutral pose, with every hinge's ``ref`` at the joint's
neutral angle, so a joint's ``qpos`` is the joint angle in the robot's own radians (the
angles the servos and the controller use) and its ``range`` is the layout's limits. Hinge
axes follow the signal space of :mod:`sim_stub.plant` (a positive thigh signal moves the
foot backward, a positive knee or ankle signal lifts it), so each foot site sits exactly
where :func:`sim_stub.plant.foot_position` puts the foot.

Hexapod (§2.2, Fig. 2): a hexagonal plate with a leg on each vertex; per leg a thigh yaw
joint, a knee and an ankle pitch joint. LX-224HV servos (Table X) are MuJoCo ``dcmotor``
actuators with the servo's nominal point — 11.1 V, 20 kg·cm = 1.96 N·m stall torque,
5.8 rad/s no-load speed (0.18 s per 60°; the table's "0.18 sec/rad" read as 60°) — so
torque falls linearly with speed to zero at the speed limit, driven by the servo's
position loop (``kp``, ``kd``, voltage clamped at the supply).

Quadruped (§2.1, Table VIII): a 1.0 × 0.3 × 0.12 m trunk, hips at ±0.45 m, ±0.20 m (the
1126 × 467 mm footprint), 50 kg in all; per leg a thigh and a knee pitch joint on
MIT-style PD actuators, τ = kp·(q* − q) + kd·(q̇* − q̇), clamped at 210 N·m (Table
VIII's maximum instantaneous joint torque); ``ctrl`` carries q* and q̇* per joint.
The hip abduction joints are held at neutral by the layout and are rigid here.

Chosen, not from the paper: masses of the parts, the servo loop gains (20 N·m/rad: full
torque at 5.6° of error), rotor inertias (armature), foot radii, friction 1.0, and the PD
gains. kp = 2000 N·m/rad, kd = 35 N·m·s/rad is stiff position control: standing, the
knees give 0.012 rad (twice that on two legs). The physical robot's knees give about
0.1 rad under load (Fig. 25b, 27b), which would mean kp ≈ 300 N·m/rad; with that the swing
feet of the walk and gallop barely leave the ground and the twin makes no headway in them
(the description's kp = 80 N·m/rad belongs to a smaller AK10-9 motor and cannot hold the
trunk).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

from sim_stub.geometry import HEXAPOD_BODY_RADIUS
from sim_stub.plant import LegGeometry

ROBOT = {"contype": "1", "conaffinity": "0"}
FOOT_FRICTION = "1.0 0.005 0.0001"

# foot_position's quadruped leg: the thigh hangs 0.6 rad behind the vertical and the
# knee is bent 1.2 rad at neutral.
QUAD_THIGH_ANGLE = 0.6
QUAD_KNEE_BEND = 1.2


@dataclass(frozen=True)
class ServoDrive:
    """A hobby position servo as a DC motor with a position loop (LX-224HV defaults)."""

    voltage: float = 11.1  # [V]
    stall_torque: float = 1.96  # [N·m]
    no_load_speed: float = 5.8  # [rad/s]
    kp: float = 20.0  # [N·m/rad]
    kd: float = 0.05  # [N·m·s/rad]
    armature: float = 0.002  # [kg·m²] rotor inertia through the gearbox


@dataclass(frozen=True)
class PdDrive:
    """An MIT-protocol actuator: PD on position and velocity targets, torque-limited."""

    kp: float = 2000.0  # [N·m/rad]
    kd: float = 35.0  # [N·m·s/rad]
    torque_limit: float = 210.0  # [N·m]
    armature: float = 0.04  # [kg·m²]


HEXAPOD_MASSES = {"body": 1.2, "coxa": 0.06, "femur": 0.08, "tibia": 0.05}  # [kg]
QUADRUPED_MASSES = {"body": 37.8, "thigh": 2.5, "shank": 0.5, "foot": 0.05}  # [kg]
QUADRUPED_TRUNK = (0.5, 0.15, 0.06)  # half sizes [m]
HEXAPOD_PLATE = 0.02  # half thickness [m]
HEXAPOD_FOOT = 0.01  # foot radius [m]
QUADRUPED_FOOT = 0.03  # [m]


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _hinge(body: ET.Element, name: str, axis: tuple[float, float, float], *,
           neutral: float, limits: tuple[float, float], armature: float) -> None:
    ET.SubElement(body, "joint", name=name, type="hinge", axis=_f(*axis), ref=_f(neutral),
                  range=_f(*limits), limited="true", armature=_f(armature))


def hexapod(world: ET.Element, actuators: ET.Element, legs: tuple[LegGeometry, ...],
            limits: Mapping[int, tuple[float, float]], drive: ServoDrive) -> ET.Element:
    """Add the hexapod to ``world`` (and its servos to ``actuators``); return the trunk."""
    coxa_len, femur_len, tibia_len = legs[0].segments
    height = tibia_len + HEXAPOD_FOOT
    trunk = ET.SubElement(world, "body", name="trunk", pos=_f(0, 0, height))
    ET.SubElement(trunk, "freejoint", name="root")
    m = HEXAPOD_MASSES["body"]
    r = HEXAPOD_BODY_RADIUS + 0.005
    ET.SubElement(trunk, "inertial", pos="0 0 0", mass=_f(m),
                  diaginertia=_f(m * (3 * r * r + 4 * HEXAPOD_PLATE**2) / 12,
                                 m * (3 * r * r + 4 * HEXAPOD_PLATE**2) / 12, m * r * r / 2))
    ET.SubElement(trunk, "geom", name="plate", type="mesh", mesh="hexagon",
                  rgba=".3 .35 .45 1", attrib=ROBOT)
    ET.SubElement(trunk, "site", name="imu", pos="0 0 0", size="0.01")
    for leg in legs:
        if leg.ankle is None:
            raise ValueError(f"hexapod leg {leg.name!r} needs an ankle joint")
        d_thigh, d_knee, d_ankle = leg.direction
        n_thigh, n_knee, n_ankle = leg.neutral
        base = ET.SubElement(trunk, "body", name=f"{leg.name}_coxa",
                             pos=_f(*leg.mount, 0.0), euler=_f(0, 0, leg.mount_yaw))
        # Thigh yaw turns the coxa counter-clockwise by side·signal (sim_stub.plant).
        _hinge(base, f"{leg.name}_thigh", (0.0, 0.0, leg.side * d_thigh), neutral=n_thigh,
               limits=limits[leg.thigh], armature=drive.armature)
        ET.SubElement(base, "geom", type="capsule", size="0.012",
                      fromto=_f(0, 0, 0, coxa_len, 0, 0), mass=_f(HEXAPOD_MASSES["coxa"]),
                      attrib=ROBOT)
        femur = ET.SubElement(base, "body", name=f"{leg.name}_femur", pos=_f(coxa_len, 0, 0))
        # About −y (outward x, up z) a positive angle raises the femur and swings the tibia out.
        _hinge(femur, f"{leg.name}_knee", (0.0, -d_knee, 0.0), neutral=n_knee,
               limits=limits[leg.knee], armature=drive.armature)
        ET.SubElement(femur, "geom", type="capsule", size="0.01",
                      fromto=_f(0, 0, 0, femur_len, 0, 0), mass=_f(HEXAPOD_MASSES["femur"]),
                      attrib=ROBOT)
        tibia = ET.SubElement(femur, "body", name=f"{leg.name}_tibia", pos=_f(femur_len, 0, 0))
        _hinge(tibia, f"{leg.name}_ankle", (0.0, -d_ankle, 0.0), neutral=n_ankle,
               limits=limits[leg.ankle], armature=drive.armature)
        ET.SubElement(tibia, "geom", type="capsule", size="0.008",
                      fromto=_f(0, 0, 0, 0, 0, -tibia_len + HEXAPOD_FOOT),
                      mass=_f(HEXAPOD_MASSES["tibia"]), attrib=ROBOT)
        ET.SubElement(tibia, "geom", name=f"{leg.name}_foot", type="sphere",
                      size=_f(HEXAPOD_FOOT), pos=_f(0, 0, -tibia_len), mass="0.005",
                      friction=FOOT_FRICTION, attrib=ROBOT)
        ET.SubElement(tibia, "site", name=f"{leg.name}_foot", pos=_f(0, 0, -tibia_len),
                      size="0.005")
        for role in ("thigh", "knee", "ankle"):
            ET.SubElement(
                actuators, "dcmotor", name=f"{leg.name}_{role}", joint=f"{leg.name}_{role}",
                nominal=_f(drive.voltage, drive.stall_torque, drive.no_load_speed),
                input="pos", controller=_f(drive.kp, 0, drive.kd, 0, 0, drive.voltage),
            )
    return trunk


def hexagon_mesh(asset: ET.Element) -> None:
    """The hexapod's plate: a regular hexagon with the legs on its vertices (Fig. 2a)."""
    r = HEXAPOD_BODY_RADIUS + 0.005
    corners = [(r * math.cos(math.radians(a)), r * math.sin(math.radians(a)))
               for a in (30, 90, 150, 210, 270, 330)]
    vertex = [v for x, y in corners for z in (-HEXAPOD_PLATE, HEXAPOD_PLATE) for v in (x, y, z)]
    ET.SubElement(asset, "mesh", name="hexagon", vertex=_f(*vertex))


def quadruped(world: ET.Element, actuators: ET.Element, legs: tuple[LegGeometry, ...],
              limits: Mapping[int, tuple[float, float]], drive: PdDrive) -> ET.Element:
    """Add the quadruped to ``world`` (and its PD actuators); return the trunk."""
    thigh_len, shank_len = legs[0].segments
    height = (thigh_len + shank_len) * math.cos(QUAD_THIGH_ANGLE) + QUADRUPED_FOOT
    trunk = ET.SubElement(world, "body", name="trunk", pos=_f(0, 0, height))
    ET.SubElement(trunk, "freejoint", name="root")
    ET.SubElement(trunk, "geom", name="plate", type="box", size=_f(*QUADRUPED_TRUNK),
                  mass=_f(QUADRUPED_MASSES["body"]), rgba=".3 .35 .45 1", attrib=ROBOT)
    ET.SubElement(trunk, "site", name="imu", pos="0 0 0", size="0.02")
    s, c = math.sin(QUAD_THIGH_ANGLE), math.cos(QUAD_THIGH_ANGLE)
    for leg in legs:
        d_thigh, d_knee = leg.direction
        n_thigh, n_knee = leg.neutral
        thigh = ET.SubElement(trunk, "body", name=f"{leg.name}_thigh_link",
                              pos=_f(*leg.mount, 0.0))
        # A positive turn about +y swings a hanging link backward (−x).
        _hinge(thigh, f"{leg.name}_thigh", (0.0, d_thigh, 0.0), neutral=n_thigh,
               limits=limits[leg.thigh], armature=drive.armature)
        knee = (-thigh_len * s, 0.0, -thigh_len * c)
        ET.SubElement(thigh, "geom", type="capsule", size="0.04", fromto=_f(0, 0, 0, *knee),
                      mass=_f(QUADRUPED_MASSES["thigh"]), attrib=ROBOT)
        shank = ET.SubElement(thigh, "body", name=f"{leg.name}_shank", pos=_f(*knee))
        # Lift bends the knee further: the shank turns forward, about −y.
        _hinge(shank, f"{leg.name}_knee", (0.0, -d_knee, 0.0), neutral=n_knee,
               limits=limits[leg.knee], armature=drive.armature)
        angle = QUAD_THIGH_ANGLE - QUAD_KNEE_BEND  # shank from the vertical at neutral
        foot = (-shank_len * math.sin(angle), 0.0, -shank_len * math.cos(angle))
        ET.SubElement(shank, "geom", type="capsule", size="0.025", fromto=_f(0, 0, 0, *foot),
                      mass=_f(QUADRUPED_MASSES["shank"]), attrib=ROBOT)
        ET.SubElement(shank, "geom", name=f"{leg.name}_foot", type="sphere",
                      size=_f(QUADRUPED_FOOT), pos=_f(*foot),
                      mass=_f(QUADRUPED_MASSES["foot"]), friction=FOOT_FRICTION, attrib=ROBOT)
        ET.SubElement(shank, "site", name=f"{leg.name}_foot", pos=_f(*foot), size="0.01")
        for role in ("thigh", "knee"):
            ET.SubElement(
                actuators, "pid", name=f"{leg.name}_{role}", joint=f"{leg.name}_{role}",
                kp=_f(drive.kp), kv=_f(drive.kd), input="pos vel",
                forcerange=_f(-drive.torque_limit, drive.torque_limit), forcelimited="true",
            )
    return trunk
