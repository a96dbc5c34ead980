"""MJCF bodies and actuators of the two twins, built from the robot's description.

Both robots are assembled in their neutral pose, with every hinge's ``ref`` at the joint's
neutral angle, so a joint's ``qpos`` is the joint angle in the robot's own radians (the
angles the servos and the controller use) and its ``range`` is the layout's limits. Hinge
axes follow the signal space of :mod:`sim_stub.plant` (a positive thigh signal moves the
foot backward, a positive knee or ankle signal lifts it), so each foot site sits exactly
where :func:`sim_stub.plant.foot_position` puts the foot. Dimensions, the whole robot's
mass and the actuator model come from the description (:class:`sim_stub.geometry.Body`,
:class:`~sim_stub.geometry.Servo`, :class:`~sim_stub.geometry.PdJoint`).

Hexapod (§2.2, Fig. 2): a hexagonal plate with a leg on each vertex; per leg a thigh yaw
joint, a knee and an ankle pitch joint, each an LX-224HV servo (Table X) as a MuJoCo
``dcmotor`` with the servo's nominal point, so torque falls linearly with speed to zero
at the no-load speed, driven by the servo's own position loop (voltage clamped at the
supply).

Quadruped (§2.1, Table VIII): a box trunk with the hips at its corners; per leg a thigh
and a knee pitch joint on MIT-protocol PD actuators, τ = kp·(q* − q) + kd·(q̇* − q̇),
clamped at the motor model's torque; ``ctrl`` carries q* and q̇* per joint, the gains are
each joint's own from the description. The hip abduction joints are held at neutral by
the layout and are rigid here.

What the paper does not give is chosen here, the same for every experiment, and
documented with its source in docs/twin.md: how the mass splits between trunk and legs
(:data:`QUADRUPED_MASS_SHARE`, :data:`HEXAPOD_MASS_SHARE`), link radii (inertias follow
from uniform-density geoms), rotor inertia (armature), joint friction, foot friction and
contact softness (MuJoCo's defaults).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping

from sim_stub.geometry import Body, PdJoint, Servo
from sim_stub.plant import LegGeometry

ROBOT = {"contype": "1", "conaffinity": "0"}
# Sliding, torsional, rolling friction of a rubber foot (MuJoCo's default sliding 1.0;
# Menagerie's ANYmal C feet 0.8, the ground here 1.0, and MuJoCo takes the larger);
# torsional and rolling small so that a point foot still pivots.
FOOT_FRICTION = "1.0 0.005 0.0001"

# foot_position's quadruped leg: the thigh hangs 0.6 rad behind the vertical and the
# knee is bent 1.2 rad at neutral.
QUAD_THIGH_ANGLE = 0.6
QUAD_KNEE_BEND = 1.2

# Share of the whole robot's mass in each link of one leg (the trunk carries the rest).
# Quadruped: ANYmal C (Menagerie) puts 3.1 kg in a thigh and 0.6 kg in a shank of a
# 45 kg robot whose hip modules sit on the trunk; the shares here are 2.5 / 0.5 kg of 50.
QUADRUPED_MASS_SHARE = {"thigh": 0.05, "shank": 0.01, "foot": 0.001}
# Hexapod: LX-224HV servos of about 60 g at the coxa and femur, a light tibia and foot.
HEXAPOD_MASS_SHARE = {"coxa": 0.06 / 2.37, "femur": 0.08 / 2.37, "tibia": 0.05 / 2.37,
                      "foot": 0.005 / 2.37}
# Reflected rotor inertia [kg·m²]: LX-224HV ~0.002 through its 1:~250 gearbox; a 210 N·m
# quadruped joint ~0.04 (a ~5e-4 kg·m² rotor through a ~9:1 reduction).
HEXAPOD_ARMATURE = 0.002
QUADRUPED_ARMATURE = 0.04
HEXAPOD_PLATE_MARGIN = 0.005  # [m] plate beyond the hip circle


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _hinge(body: ET.Element, name: str, axis: tuple[float, float, float], *,
           neutral: float, limits: tuple[float, float], armature: float) -> None:
    ET.SubElement(body, "joint", name=name, type="hinge", axis=_f(*axis), ref=_f(neutral),
                  range=_f(*limits), limited="true", armature=_f(armature))


def hexapod(world: ET.Element, actuators: ET.Element, legs: tuple[LegGeometry, ...],
            limits: Mapping[int, tuple[float, float]], *, body: Body, servo: Servo
            ) -> ET.Element:
    """Add the hexapod to ``world`` (and its servos to ``actuators``); return the trunk."""
    coxa_len, femur_len, tibia_len = body.segments
    foot_r = body.foot_radius
    height = tibia_len + foot_r
    share = HEXAPOD_MASS_SHARE
    trunk = ET.SubElement(world, "body", name="trunk", pos=_f(0, 0, height))
    ET.SubElement(trunk, "freejoint", name="root")
    m = body.mass * (1.0 - len(legs) * sum(share.values()))
    r, half_t = body.trunk[0] / 2, body.trunk[2] / 2
    ET.SubElement(trunk, "inertial", pos="0 0 0", mass=_f(m),
                  diaginertia=_f(m * (3 * r * r + 4 * half_t**2) / 12,
                                 m * (3 * r * r + 4 * half_t**2) / 12, m * r * r / 2))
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
               limits=limits[leg.thigh], armature=HEXAPOD_ARMATURE)
        ET.SubElement(base, "geom", type="capsule", size="0.012",
                      fromto=_f(0, 0, 0, coxa_len, 0, 0), mass=_f(body.mass * share["coxa"]),
                      attrib=ROBOT)
        femur = ET.SubElement(base, "body", name=f"{leg.name}_femur", pos=_f(coxa_len, 0, 0))
        # About −y (outward x, up z) a positive angle raises the femur and swings the tibia out.
        _hinge(femur, f"{leg.name}_knee", (0.0, -d_knee, 0.0), neutral=n_knee,
               limits=limits[leg.knee], armature=HEXAPOD_ARMATURE)
        ET.SubElement(femur, "geom", type="capsule", size="0.01",
                      fromto=_f(0, 0, 0, femur_len, 0, 0), mass=_f(body.mass * share["femur"]),
                      attrib=ROBOT)
        tibia = ET.SubElement(femur, "body", name=f"{leg.name}_tibia", pos=_f(femur_len, 0, 0))
        _hinge(tibia, f"{leg.name}_ankle", (0.0, -d_ankle, 0.0), neutral=n_ankle,
               limits=limits[leg.ankle], armature=HEXAPOD_ARMATURE)
        ET.SubElement(tibia, "geom", type="capsule", size="0.008",
                      fromto=_f(0, 0, 0, 0, 0, -tibia_len + foot_r),
                      mass=_f(body.mass * share["tibia"]), attrib=ROBOT)
        ET.SubElement(tibia, "geom", name=f"{leg.name}_foot", type="sphere",
                      size=_f(foot_r), pos=_f(0, 0, -tibia_len),
                      mass=_f(body.mass * share["foot"]), friction=FOOT_FRICTION, attrib=ROBOT)
        ET.SubElement(tibia, "site", name=f"{leg.name}_foot", pos=_f(0, 0, -tibia_len),
                      size="0.005")
        for role in ("thigh", "knee", "ankle"):
            ET.SubElement(
                actuators, "dcmotor", name=f"{leg.name}_{role}", joint=f"{leg.name}_{role}",
                nominal=_f(servo.voltage, servo.stall_torque, servo.no_load_speed),
                input="pos", controller=_f(servo.kp, 0, servo.kd, 0, 0, servo.voltage),
            )
    return trunk


def hexagon_mesh(asset: ET.Element, body: Body) -> None:
    """The hexapod's plate: a regular hexagon with the legs on its vertices (Fig. 2a)."""
    r, half_t = body.trunk[0] / 2, body.trunk[2] / 2
    corners = [(r * math.cos(math.radians(a)), r * math.sin(math.radians(a)))
               for a in (30, 90, 150, 210, 270, 330)]
    vertex = [v for x, y in corners for z in (-half_t, half_t) for v in (x, y, z)]
    ET.SubElement(asset, "mesh", name="hexagon", vertex=_f(*vertex))


def quadruped(world: ET.Element, actuators: ET.Element, legs: tuple[LegGeometry, ...],
              limits: Mapping[int, tuple[float, float]], *, body: Body,
              drives: Mapping[int, PdJoint]) -> ET.Element:
    """Add the quadruped to ``world`` (and a PD actuator per driven joint, ``drives`` by
    joint-vector index); return the trunk."""
    thigh_len, shank_len = body.segments
    foot_r = body.foot_radius
    share = QUADRUPED_MASS_SHARE
    height = (thigh_len + shank_len) * math.cos(QUAD_THIGH_ANGLE) + foot_r
    trunk = ET.SubElement(world, "body", name="trunk", pos=_f(0, 0, height))
    ET.SubElement(trunk, "freejoint", name="root")
    m = body.mass * (1.0 - len(legs) * sum(share.values()))
    ET.SubElement(trunk, "geom", name="plate", type="box", size=_f(*(v / 2 for v in body.trunk)),
                  mass=_f(m), rgba=".3 .35 .45 1", attrib=ROBOT)
    ET.SubElement(trunk, "site", name="imu", pos="0 0 0", size="0.02")
    s, c = math.sin(QUAD_THIGH_ANGLE), math.cos(QUAD_THIGH_ANGLE)
    for leg in legs:
        d_thigh, d_knee = leg.direction
        n_thigh, n_knee = leg.neutral
        thigh = ET.SubElement(trunk, "body", name=f"{leg.name}_thigh_link",
                              pos=_f(*leg.mount, 0.0))
        # A positive turn about +y swings a hanging link backward (−x).
        _hinge(thigh, f"{leg.name}_thigh", (0.0, d_thigh, 0.0), neutral=n_thigh,
               limits=limits[leg.thigh], armature=QUADRUPED_ARMATURE)
        knee = (-thigh_len * s, 0.0, -thigh_len * c)
        ET.SubElement(thigh, "geom", type="capsule", size="0.04", fromto=_f(0, 0, 0, *knee),
                      mass=_f(body.mass * share["thigh"]), attrib=ROBOT)
        shank = ET.SubElement(thigh, "body", name=f"{leg.name}_shank", pos=_f(*knee))
        # Lift bends the knee further: the shank turns forward, about −y.
        _hinge(shank, f"{leg.name}_knee", (0.0, -d_knee, 0.0), neutral=n_knee,
               limits=limits[leg.knee], armature=QUADRUPED_ARMATURE)
        angle = QUAD_THIGH_ANGLE - QUAD_KNEE_BEND  # shank from the vertical at neutral
        foot = (-shank_len * math.sin(angle), 0.0, -shank_len * math.cos(angle))
        ET.SubElement(shank, "geom", type="capsule", size="0.025", fromto=_f(0, 0, 0, *foot),
                      mass=_f(body.mass * share["shank"]), attrib=ROBOT)
        ET.SubElement(shank, "geom", name=f"{leg.name}_foot", type="sphere",
                      size=_f(foot_r), pos=_f(*foot),
                      mass=_f(body.mass * share["foot"]), friction=FOOT_FRICTION, attrib=ROBOT)
        ET.SubElement(shank, "site", name=f"{leg.name}_foot", pos=_f(*foot), size="0.01")
        for role, index in (("thigh", leg.thigh), ("knee", leg.knee)):
            drive = drives[index]
            ET.SubElement(
                actuators, "pid", name=f"{leg.name}_{role}", joint=f"{leg.name}_{role}",
                kp=_f(drive.kp), kv=_f(drive.kd), input="pos vel",
                forcerange=_f(-drive.torque_limit, drive.torque_limit), forcelimited="true",
            )
    return trunk
