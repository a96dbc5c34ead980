"""The simulated robot: every device of a description behind its real transport, and a plant.

:class:`SimWorld` builds, from a :class:`WorldSpec`, LX-224HV buses on ptys, MIT motors
served to other processes by a socketcand server on 127.0.0.1 (the motors run in the
server's one thread), and an IMU on a pty; a plant thread moves the body and feeds its attitude to
the IMU. With ``plant`` "kinematic" (:class:`~sim_stub.plant.KinematicPlant`) it reads
where the devices hold the joints. With "mujoco" (the physics twin,
:class:`~sim_stub.twin.plant.TwinPlant`) servos' own motions become the twin's targets and
the servos report the twin's joint angles; MIT motors are the twin's joints: each plant
step runs the command every motor holds on its joint in the twin and hands the joint's
angle and speed back to the motor, which reports them. So a driver feels the load, as on
the robot. Given a socket, the plant
thread also sends the trunk's true pose after every step on that side channel
(:mod:`sim_stub.pose`): the ground truth a recording may carry, which no simulated device
reveals.

:func:`serve_world` runs a world in a separate process (``gaitd sim`` does this, so the
simulators never compete with the control loop for the GIL) and answers requests on a
pipe: endpoints, joint positions, body state, a history of both, fault injection, and a
push on the trunk.
"""

from __future__ import annotations

import itertools
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any, Literal, cast

import numpy as np
import numpy.typing as npt

from drivers.lx224.protocol import CENTER_UNITS, UNIT_RAD
from sim_stub import lx224_faults
from sim_stub.geometry import Body, LegJoints, PdJoint, Servo, build_legs
from sim_stub.imu import SimImu
from sim_stub.lx224_bus import SimServoBus
from sim_stub.mit_motor import SimMitMotors, SimMotor, SimMotorSpec
from sim_stub.plant import (
    BodyState,
    DrivenPlant,
    JointDrives,
    KinematicPlant,
    MeasuredPlant,
    Plant,
)
from sim_stub.pose import PosePublisher
from sim_stub.socketcand import HOST, SocketcandServer
from sim_stub.terrain import terrain_named

FloatArray = npt.NDArray[np.float64]

STALL_S = 0.02
"""A plant step this long after the last one is a stall: the host starved the world, and
the body it moves jumped (a real body moves on; a robot falls over in about 0.25 s)."""


@dataclass(frozen=True)
class SimJoint:
    """One simulated joint: which device moves it and how device units map to radians."""

    index: int  # position in the joint vector
    device_id: int
    sign: int = 1
    center_units: int = CENTER_UNITS  # LX-224HV
    zero_offset: float = 0.0  # MIT: joint angle at the motor's zero [rad]
    motor_model: str = "AK80-9"
    reply_length: int = 8
    initial: float = 0.0  # joint angle at power-up [rad]


@dataclass(frozen=True)
class SimBus:
    name: str
    type: Literal["lx224", "mit_can"]
    joints: tuple[SimJoint, ...]
    baud: int = 115200


@dataclass(frozen=True)
class WorldSpec:
    kind: Literal["hexapod", "quadruped"]
    buses: tuple[SimBus, ...]
    legs: tuple[LegJoints, ...]
    imu_protocol: str | None = None
    imu_rate_hz: float = 100.0
    imu_mounting: tuple[float, float, float] = (0.0, 0.0, 0.0)  # sensor on the body [rad]
    terrain: str = "flat"
    plant_rate_hz: float = 200.0
    history_every: int = 2  # keep every n-th plant step in the history
    n_joints: int = field(default=0)
    plant: Literal["kinematic", "mujoco"] = "kinematic"
    joint_limits: tuple[tuple[float, float], ...] = ()  # per joint [rad]; the twin needs them
    body: Body | None = None  # the description's; None: the paper's robot of this kind
    # the twin's actuators: the servo model, or (joint index, PD drive) per MIT joint
    actuator: Servo | tuple[tuple[int, PdJoint], ...] | None = None


class SimWorld:
    """Devices, transports and the plant of one simulated robot (see module docstring)."""

    def __init__(self, spec: WorldSpec, pose_out: socket.socket | None = None) -> None:
        """``pose_out``: the world end of a :func:`sim_stub.pose.pose_channel`, or None."""
        self.spec = spec
        n = spec.n_joints or sum(len(b.joints) for b in spec.buses)
        self._n = n
        self._lx: dict[str, SimServoBus] = {}
        self._mit: dict[str, SimMitMotors] = {}
        self._server: SocketcandServer | None = None
        self._imu: SimImu | None = None
        self._plant = _plant(spec, n)
        # MIT motors are the twin's joints (module docstring); servos only set its targets.
        has_mit = any(b.type == "mit_can" for b in spec.buses)
        self._driven = cast(DrivenPlant, self._plant) if spec.plant == "mujoco" and has_mit \
            else None
        self._measured = cast(MeasuredPlant, self._plant) if spec.plant == "mujoco" else None
        self._poses = PosePublisher(pose_out) if pose_out is not None else None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._positions = np.zeros(n)
        # Per MIT bus, its motors and each joint with its motor (CAN IDs are fixed).
        self._motor_pairs: list[tuple[SimMitMotors, list[tuple[SimJoint, SimMotor]]]] = []
        self.history: list[tuple[float, tuple[float, ...], BodyState]] = []
        self.stalls: list[tuple[float, float]] = []  # (monotonic s, length s), STALL_S or more
        try:
            self._open_devices()
        except BaseException:
            self.close()
            raise

    def _open_devices(self) -> None:
        mit_buses = [bus.name for bus in self.spec.buses if bus.type == "mit_can"]
        if mit_buses:
            self._server = SocketcandServer(mit_buses)
        for bus in self.spec.buses:
            if bus.type == "lx224":
                units = [j.center_units + j.sign * j.initial / UNIT_RAD for j in bus.joints]
                self._lx[bus.name] = SimServoBus(
                    [j.device_id for j in bus.joints],
                    baud=bus.baud,
                    positions=[round(u) for u in units],
                )
            else:
                assert self._server is not None
                specs = [
                    SimMotorSpec(
                        can_id=j.device_id,
                        model=j.motor_model,
                        reply_length=j.reply_length,
                        position=j.sign * (j.initial - j.zero_offset),
                        inertia=0.05,
                        damping=0.5,
                    )
                    for j in bus.joints
                ]
                motors = SimMitMotors(self._server.bus(bus.name), specs,
                                      dynamics=self.spec.plant == "kinematic")
                self._server.serve_motors(bus.name, motors)
                self._mit[bus.name] = motors
        self._motor_pairs = [
            (self._mit[bus.name], [(j, self._mit[bus.name].motor(j.device_id))
                                   for j in bus.joints])
            for bus in self.spec.buses if bus.type == "mit_can"
        ]
        if self.spec.imu_protocol is not None:
            self._imu = SimImu(
                self.spec.imu_protocol,
                self.spec.imu_rate_hz,
                self._attitude,
                mounting=self.spec.imu_mounting,
            )

    def _attitude(self) -> tuple[float, float, float]:
        s = self._plant.state
        return s.roll, s.pitch, s.yaw

    # ----------------------------------------------------------------- life cycle
    def start(self) -> None:
        for sim in self._lx.values():
            sim.start()
        if self._server is not None:
            self._server.start()
        if self._imu is not None:
            self._imu.start()
        self._thread = threading.Thread(target=self._run_plant, name="sim-plant", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._imu is not None:
            self._imu.close()
        if self._server is not None:
            self._server.close()
        for sim in self._lx.values():
            sim.close()
        if self._poses is not None:
            self._poses.close()
        self._lx.clear()
        self._mit.clear()

    def endpoints(self) -> dict[str, dict[str, Any]]:
        """How a driver reaches each device: bus name (and ``imu``) → connection fields."""
        out: dict[str, dict[str, Any]] = {n: {"port": s.port} for n, s in self._lx.items()}
        for name in self._mit:
            assert self._server is not None
            out[name] = {
                "interface": "socketcand",
                "channel": name,
                "options": {"host": HOST, "port": self._server.port},
            }
        if self._imu is not None:
            out["imu"] = {"port": self._imu.port}
        return out

    # ----------------------------------------------------------------- state
    def joint_positions(self) -> FloatArray:
        """Where every joint is now [rad], as the devices hold them."""
        q = np.zeros(self._n)
        for bus in self.spec.buses:
            if bus.type == "lx224":
                sim = self._lx[bus.name]
                for j in bus.joints:
                    units = sim.servo(j.device_id).position_units
                    q[j.index] = j.sign * (units - j.center_units) * UNIT_RAD
            else:
                motors = self._mit[bus.name]
                for j in bus.joints:
                    q[j.index] = j.zero_offset + j.sign * motors.motor(j.device_id).position
        return q

    def limp(self) -> list[bool]:
        """Per joint: True if its device applies no holding torque (unloaded servo, MIT
        motor outside motor mode or commanded with zero gains)."""
        out = [False] * self._n
        for bus in self.spec.buses:
            for j in bus.joints:
                if bus.type == "lx224":
                    out[j.index] = not self._lx[bus.name].servo(j.device_id).loaded
                else:
                    m = self._mit[bus.name].motor(j.device_id)
                    out[j.index] = not m.in_motor_mode or (m.command.kp == 0 and m.command.kd == 0)
        return out

    @property
    def body(self) -> BodyState:
        return self._plant.state

    def _run_plant(self) -> None:
        period = 1.0 / self.spec.plant_rate_hz
        last = time.monotonic()
        driven = self._driven
        if driven is not None:
            driven.place(self.joint_positions())
        for step in itertools.count():
            if self._stop.wait(period):
                return
            now = time.monotonic()
            if now - last >= STALL_S:
                self.stalls.append((now, now - last))
            with self._lock:
                if driven is not None:
                    body = driven.drive(now - last, self._motor_drives())
                    self._feel_joints(driven)
                    q = self.joint_positions()
                else:
                    q = self.joint_positions()
                    body = self._plant.step(now - last, q)
                    if self._measured is not None:
                        self._feel_servos(self._measured)
                if step % self.spec.history_every == 0:
                    self.history.append((now, tuple(float(v) for v in q), body))
            if self._poses is not None:
                self._poses.publish(now, body, self._plant.fell)
            last = now

    def _motor_drives(self) -> JointDrives:
        """The control law every MIT motor runs now, in joint units."""
        p, v, kp, kd, tau = ([0.0] * self._n for _ in range(5))
        for motors, pairs in self._motor_pairs:
            with motors.lock:
                for j, m in pairs:
                    c, i = m.applied, j.index
                    p[i], v[i] = j.zero_offset + j.sign * c.position, j.sign * c.velocity
                    kp[i], kd[i], tau[i] = c.kp, c.kd, j.sign * c.torque
        return JointDrives(*(np.array(a) for a in (p, v, kp, kd, tau)))

    def _feel_joints(self, plant: DrivenPlant) -> None:
        """Hand each MIT motor its joint's angle and speed in ``plant`` (its encoder)."""
        q, qd = plant.joint_positions.tolist(), plant.joint_velocities.tolist()
        for motors, pairs in self._motor_pairs:
            with motors.lock:
                for j, m in pairs:
                    m.position = j.sign * (q[j.index] - j.zero_offset)
                    m.velocity = j.sign * qd[j.index]

    def _feel_servos(self, plant: MeasuredPlant) -> None:
        """Hand each LX servo its joint's angle in ``plant`` (its potentiometer)."""
        q = plant.joint_positions
        for bus in self.spec.buses:
            if bus.type != "lx224":
                continue
            sim = self._lx[bus.name]
            for j in bus.joints:
                servo = sim.servo(j.device_id)
                servo.felt_shaft_units = (j.center_units + j.sign * float(q[j.index]) / UNIT_RAD
                                          + servo.offset)

    def push(self, velocity: tuple[float, float, float]) -> None:
        """Push the body: add ``velocity`` (vx, vy, vz) [m/s, world frame] to its trunk
        (:meth:`sim_stub.twin.plant.TwinPlant.push`); only the physics body can be pushed."""
        push = getattr(self._plant, "push", None)
        if push is None:
            raise ValueError("only the physics body (plant 'mujoco') can be pushed")
        with self._lock:
            push(velocity)

    # ----------------------------------------------------------------- faults
    def inject(self, bus: str, fault: str, **kwargs: Any) -> None:
        """Inject a named fault: LX-224 ``Absent``, ``Silent``, ``DropReplies`` … (classes
        of :mod:`sim_stub.lx224_faults`), MIT ``silent``/``error_code``/``delay`` (keyword
        arguments of :meth:`SimMitMotors.inject`), or ``imu quiet`` / ``imu resume``."""
        if bus == "imu":
            if self._imu is None:
                raise ValueError("this robot has no IMU")
            {"quiet": self._imu.go_quiet, "resume": self._imu.resume}[fault]()
        elif bus in self._lx:
            self._lx[bus].inject(getattr(lx224_faults, fault)(**kwargs))
        elif bus in self._mit:
            self._mit[bus].inject(**kwargs)
        else:
            raise ValueError(f"unknown bus {bus!r}; have {', '.join([*self._lx, *self._mit])}")


def _plant(spec: WorldSpec, n_joints: int) -> Plant:
    legs = build_legs(spec.kind, spec.legs, spec.body)
    if spec.plant == "kinematic":
        return KinematicPlant(legs, terrain_named(spec.terrain))
    if spec.plant != "mujoco":
        raise ValueError(f"unknown plant {spec.plant!r}; known: kinematic, mujoco")
    if len(spec.joint_limits) != n_joints:
        raise ValueError(f"the mujoco plant needs limits for all {n_joints} joints, "
                         f"got {len(spec.joint_limits)}")
    # Imported here: MuJoCo is the optional "sim" extra, and the kinematic world needs none.
    from sim_stub.twin.model import build_twin  # noqa: PLC0415
    from sim_stub.twin.plant import TwinPlant  # noqa: PLC0415

    limits = dict(enumerate(spec.joint_limits))
    actuator = dict(spec.actuator) if isinstance(spec.actuator, tuple) else spec.actuator
    return TwinPlant(build_twin(spec.kind, legs, limits, n_joints, body=spec.body,
                                actuator=actuator, terrain=spec.terrain))


def serve_world(spec: WorldSpec, conn: Connection, pose_out: socket.socket | None = None
                ) -> None:
    """Process entry point: run a world and answer ``(op, kwargs)`` requests until ``stop``;
    send its true pose on ``pose_out`` (see :class:`SimWorld`) if given.

    Replies are ``("ok", value)`` or ``("error", message)``.
    """
    # A dozen device threads share this process's GIL; hand it over every 0.5 ms instead of
    # 5 ms so that no simulated bus goes quiet for longer than a real one would.
    sys.setswitchinterval(0.0005)
    try:
        world = SimWorld(spec, pose_out)
    except Exception as err:
        conn.send(("error", f"{type(err).__name__}: {err}"))
        return
    handlers: dict[str, Callable[..., Any]] = {
        "endpoints": world.endpoints,
        "positions": lambda: world.joint_positions().tolist(),
        "body": lambda: world.body,
        "limp": world.limp,
        "history": lambda: list(world.history),
        "stalls": lambda: list(world.stalls),
        "inject": world.inject,
        "push": world.push,
    }
    try:
        world.start()
        conn.send(("ok", world.endpoints()))
        while True:
            op, kwargs = conn.recv()
            if op == "stop":
                conn.send(("ok", None))
                return
            try:
                conn.send(("ok", handlers[op](**kwargs)))
            except Exception as err:
                conn.send(("error", f"{type(err).__name__}: {err}"))
    except (EOFError, OSError):
        return  # the service went away: shut down with it
    finally:
        world.close()
