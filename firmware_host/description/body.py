"""The ``[geometry]``, ``[trunk]`` and ``[actuator]`` tables: the robot's body (issue 12).

They are what the MuJoCo twin (:mod:`sim_stub.twin`), the kinematic plant and the
amplitude design (Eq. 7–10) are built from, so ``gaitd sim --physics --config FILE``
simulates the robot the file describes and nothing else:

    [geometry]  segments = [...] (hexapod: coxa, femur, tibia; quadruped: thigh, shank) [m]
                hip = [x, y] (quadruped: front-left hip from the trunk centre) [m]
                hip_radius (hexapod: centre to each thigh axis) [m]
                foot_radius [m]
    [trunk]     size = [x, y, z] [m], mass (the whole robot) [kg]
    [actuator]  LX-224HV robots: voltage [V], stall_torque [N·m], no_load_speed [rad/s],
                kp [N·m/rad], kd [N·m·s/rad] (the servo's own position loop)

An MIT-protocol joint's actuator is the joint's own ``motor_model`` (its torque range
clamps the twin's torque), ``kp`` and ``kd``. A description without these tables gets the
body of the paper's robot of its kind (:data:`sim_stub.geometry.SHIPPED_BODIES`).
"""

from __future__ import annotations

from drivers.mit_can.models import MODELS, MotorLimits
from firmware_host.description.model import JointDescription
from firmware_host.description.reader import TableReader
from sim_stub.geometry import HEXAPOD_SERVO, SHIPPED_BODIES, Body, PdJoint, Servo


def read_body(root: TableReader, kind: str) -> Body:
    """``[geometry]`` and ``[trunk]`` of a ``kind`` robot (module docstring)."""
    shipped = SHIPPED_BODIES[kind]
    if not root.has("geometry") and not root.has("trunk"):
        return shipped
    geo = root.table("geometry")
    n = len(shipped.segments)
    segments = tuple(geo.numbers("segments", n))
    for i, length in enumerate(segments):
        if not 0.005 <= length <= 5.0:
            raise geo.error("segments", f"segment {i} is {length} m; allowed 0.005–5 m")
    if kind == "hexapod":
        hip = (geo.number("hip_radius", lo=0.01, hi=5.0), 0.0)
    else:
        x, y = geo.numbers("hip", 2)
        for name, value in (("x", x), ("y", y)):
            if not 0.01 <= value <= 5.0:
                raise geo.error("hip", f"{name} = {value} m; allowed 0.01–5 m")
        hip = (x, y)
    foot = geo.number("foot_radius", lo=0.001, hi=0.5)
    geo.finish()
    trunk = root.table("trunk")
    size = tuple(trunk.numbers("size", 3))
    if not all(0.005 <= v <= 10.0 for v in size):
        raise trunk.error("size", f"{list(size)} m; each side must be 0.005–10 m")
    mass = trunk.number("mass", lo=0.01, hi=2000.0)
    trunk.finish()
    if kind == "hexapod" and size[0] < 2 * hip[0]:
        raise root.error("trunk", f"size x {size[0]} m (the plate's diameter) is smaller "
                                  f"than the hip circle, 2·hip_radius = {2 * hip[0]} m")
    return Body(segments, hip, foot, (size[0], size[1], size[2]), mass)


def read_servo(root: TableReader, has_servos: bool) -> Servo | None:
    """``[actuator]``: the LX-224HV servo model of a robot with serial servos (None
    without; the paper's LX-224HV, Table X, if the table is absent)."""
    if not has_servos:
        if root.has("actuator"):
            raise root.error("actuator", "only robots with lx224 servos take an [actuator] "
                                         "table; an MIT joint's actuator is its motor_model, "
                                         "kp and kd")
        return None
    if not root.has("actuator"):
        return HEXAPOD_SERVO
    r = root.table("actuator")
    servo = Servo(
        voltage=r.number("voltage", lo=1.0, hi=60.0),
        stall_torque=r.number("stall_torque", lo=0.01, hi=100.0),
        no_load_speed=r.number("no_load_speed", lo=0.1, hi=100.0),
        kp=r.number("kp", lo=0.01, hi=1000.0),
        kd=r.number("kd", 0.0, lo=0.0, hi=100.0),
    )
    r.finish()
    return servo




def motor_limits(model: str) -> MotorLimits:
    """The ranges of a ``motor_model`` (a name of the driver's table, as the loader checks)."""
    return MODELS[model]


def pd_joint(joint: JointDescription) -> PdJoint:
    """The twin's drive of an MIT joint: its gains, clamped at its motor's torque range."""
    return PdJoint(joint.kp, joint.kd, motor_limits(joint.motor_model).t_max)
