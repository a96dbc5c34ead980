"""The physics twin as the simulation's plant (:class:`sim_stub.plant.Plant`).

:class:`TwinPlant` advances the MuJoCo model by the elapsed time in whole 2 ms steps (the
remainder carries over to the next call, so physics time tracks the caller's time
exactly), driven one of two ways:

- :meth:`~TwinPlant.drive` (MIT motors): each motor *is* its joint. The twin's PD
  actuator runs the motor's own law on the twin's joint, with the gains, targets and
  feed-forward torque of the command the motor holds (:class:`sim_stub.plant.JointDrives`),
  held between calls as the firmware holds a command between frames; the caller reads the
  joint back (:attr:`~TwinPlant.joint_positions`, :attr:`~TwinPlant.joint_velocities`)
  as the motor's encoder. So the driver feels the load, and a motor left without gains
  lets its joint go.
- :meth:`~TwinPlant.step` (servos): the joint vector the servo simulators hold becomes the
  actuators' position targets, ramped linearly from the last call's over the steps, as
  the servos moved; the caller hands the twin's joint angles back to the servos to report
  (their potentiometers). An unloaded servo's joint is still driven (not modelled).

The first call (or :meth:`~TwinPlant.place`) sets the robot down on the ground in the pose
it is handed.

Reported: trunk position, Z-Y-X attitude, forward speed (along the trunk's x axis), the
legs whose feet touch the ground, and whether the robot has fallen (latched).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import numpy.typing as npt

from sim_stub.plant import BodyState, JointDrives
from sim_stub.twin.model import TIMESTEP, TwinModel, fallen

FloatArray = npt.NDArray[np.float64]

_DRIVE_FIELDS = ("position", "velocity", "kp", "kd", "torque")
_FALL_CHECK_EVERY = 5  # reads between two looks at the (latched) fall verdict


class TwinPlant:
    """One robot in MuJoCo behind the :class:`~sim_stub.plant.Plant` interface."""

    def __init__(self, twin: TwinModel) -> None:
        self.twin = twin
        self._data = mujoco.MjData(twin.model)
        self._started = False
        self._pending = 0.0  # [s] of the caller's time not yet stepped
        self._last = np.zeros(len(twin.joints))  # driven joint targets of the last call
        self._foot_geoms = twin.foot_geoms.tolist()
        self._reads = 0
        self._fell = False
        self._state = BodyState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                tuple(True for _ in twin.legs))

    @property
    def state(self) -> BodyState:
        return self._state

    @property
    def fell(self) -> bool:
        """True once the robot has fallen (:func:`sim_stub.twin.model.fallen`)."""
        return self._fell

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self._data.time)

    @property
    def joint_positions(self) -> FloatArray:
        """The twin's driven joint angles [rad] in the joint vector (others zero)."""
        q = np.zeros(self.twin.n_joints)
        q[self.twin.joints] = self._data.qpos[self.twin.qpos]
        return q

    @property
    def joint_velocities(self) -> FloatArray:
        """The twin's driven joint velocities [rad/s] in the joint vector (others zero)."""
        v = np.zeros(self.twin.n_joints)
        v[self.twin.joints] = self._data.qvel[self.twin.dofs]
        return v

    def place(self, joint_positions: FloatArray) -> None:
        """Set the robot down at rest on the ground in the pose ``joint_positions`` [rad],
        targets there; once, before the first step (later calls change nothing)."""
        q = self._joint_vector(joint_positions)
        if self._started:
            return
        d = self._data
        d.qpos[:] = self.twin.rest_pose(q)
        d.ctrl[self.twin.ctrl_position] = self._last = q[self.twin.joints]
        mujoco.mj_forward(self.twin.model, d)
        self._started = True

    def drive(self, dt: float, drives: JointDrives) -> BodyState:
        """Advance by ``dt`` [s] with every driven joint under its motor's law ``drives``
        (module docstring). The actuator's torque limit clamps the PD part; the
        feed-forward torque (gaitd sends none) is added to it. This plant owns its model:
        the PD gains are set in it."""
        _check_dt(dt)
        m, d, twin = self.twin.model, self._data, self.twin
        if twin.ctrl_velocity is None:
            raise ValueError(f"the {twin.kind} twin has no PD drives; step() it with positions")
        law = [np.asarray(getattr(drives, name), dtype=float) for name in _DRIVE_FIELDS]
        shaped = all(v.shape == (twin.n_joints,) for v in law)
        if not (shaped and np.isfinite(np.stack(law)).all()):
            for name in _DRIVE_FIELDS:  # name the first bad one
                self._joint_vector(getattr(drives, name), f"drive {name}", "numbers")
        position, velocity, kp, kd, torque = (v[twin.joints] for v in law)
        if not self._started:
            raise RuntimeError("place() the robot before the first drive()")
        # The PD actuator's force is −b₁·(ctrl_p − q) − b₂·(ctrl_v − q̇) with its bias
        # parameters b₁ = −kp, b₂ = −kd: the implicit integrator keeps kd's damping stable.
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kd
        d.ctrl[twin.ctrl_position] = position
        d.ctrl[twin.ctrl_velocity] = velocity
        d.qfrc_applied[twin.dofs] = torque
        self._last = position
        return self._advance(dt)

    def step(self, dt: float, joint_positions: FloatArray) -> BodyState:
        """Advance by ``dt`` [s] toward ``joint_positions`` [rad] (the joint vector)."""
        _check_dt(dt)
        q = self._joint_vector(joint_positions)
        m, d = self.twin.model, self._data
        target = q[self.twin.joints]
        self.place(q)
        if self.twin.ctrl_velocity is not None:
            d.ctrl[self.twin.ctrl_velocity] = 0.0
        n = self._steps_due(dt)
        # The devices moved from the last sample to this one: ramp the targets over the
        # steps rather than jump (a caller starved of CPU may sample rarely).
        for i in range(1, n + 1):
            d.ctrl[self.twin.ctrl_position] = self._last + (target - self._last) * (i / n)
            mujoco.mj_step(m, d)
        d.ctrl[self.twin.ctrl_position] = target
        self._last = target
        self._state = self._read()
        return self._state

    def _steps_due(self, dt: float) -> int:
        """Take ``dt`` [s] of the caller's time: the whole 2 ms steps now due."""
        self._pending += dt
        n = int(self._pending / TIMESTEP + 1e-9)
        self._pending -= n * TIMESTEP
        return n

    def _advance(self, dt: float) -> BodyState:
        for _ in range(self._steps_due(dt)):
            mujoco.mj_step(self.twin.model, self._data)
        self._state = self._read()
        return self._state

    def _joint_vector(self, values: FloatArray, what: str = "joint positions",
                      unit: str = "angles [rad]") -> FloatArray:
        v = np.asarray(values, dtype=float)
        if v.shape != (self.twin.n_joints,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{what} must be {self.twin.n_joints} finite {unit}, "
                             f"got shape {v.shape}")
        return v

    def push(self, velocity: tuple[float, float, float]) -> None:
        """Add ``velocity`` [m/s, world frame] to the trunk at once (see
        :meth:`sim_stub.twin.batch.TwinBatch.push`); takes effect from the next step."""
        v = np.asarray(velocity, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"a push is a finite (vx, vy, vz) [m/s], got {velocity!r}")
        self._data.qvel[:3] += v

    def _read(self) -> BodyState:
        # The formulas of sim_stub.twin.model.attitude and forward_speed, in plain floats:
        # the world's plant thread reads one robot every 2 ms, where numpy's per-call
        # overhead costs twenty times the arithmetic.
        d = self._data
        x, y, z, qw, qx, qy, qz = d.qpos[:7].tolist()
        vx, vy, vz = d.qvel[:3].tolist()
        roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        forward = ((1.0 - 2.0 * (qy * qy + qz * qz)) * vx + 2.0 * (qx * qy + qw * qz) * vy
                   + 2.0 * (qx * qz - qw * qy) * vz)
        self._reads += 1
        if not self._fell and self._reads % _FALL_CHECK_EVERY == 0:  # a fall lasts: sample it
            self._fell = bool(fallen(self.twin, d.qpos))
        touching: set[int] = set()
        if d.ncon:
            touching = set(d.contact.geom[: d.ncon].ravel().tolist())
        return BodyState(x, y, z, roll, pitch, yaw, forward,
                         tuple(int(g) in touching for g in self._foot_geoms))


def _check_dt(dt: float) -> None:
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f"dt must be a finite number ≥ 0 [s], got {dt!r}")
