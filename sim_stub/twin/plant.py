"""The physics twin as the simulation's plant (:class:`sim_stub.plant.Plant`).

:class:`TwinPlant` takes the joint vector the devices hold, makes it the actuators'
position targets, and advances the MuJoCo model by the elapsed time in whole 2 ms steps
(the remainder carries over to the next call, so physics time tracks the caller's time
exactly). Between two calls the targets ramp linearly from the last joint vector to the new one,
as the devices moved. The first call sets the robot down on the ground in the pose it is
handed.

Reported: trunk position, Z-Y-X attitude, forward speed (along the trunk's x axis), the
legs whose feet touch the ground, and whether the robot has fallen (latched).

Not modelled: the devices do not feel the load — a servo or motor simulator reports its
own position, not the twin's joint angle — and a joint the devices leave limp is still
driven to its last position.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import numpy.typing as npt

from sim_stub.plant import BodyState
from sim_stub.twin.model import TIMESTEP, TwinModel, attitude, fallen, forward_speed

FloatArray = npt.NDArray[np.float64]


class TwinPlant:
    """One robot in MuJoCo behind the :class:`~sim_stub.plant.Plant` interface."""

    def __init__(self, twin: TwinModel) -> None:
        self.twin = twin
        self._data = mujoco.MjData(twin.model)
        self._started = False
        self._pending = 0.0  # [s] of the caller's time not yet stepped
        self._last = np.zeros(len(twin.joints))  # driven joint targets of the last call
        self._feet = set(twin.foot_geoms.tolist())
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

    def step(self, dt: float, joint_positions: FloatArray) -> BodyState:
        """Advance by ``dt`` [s] toward ``joint_positions`` [rad] (the joint vector)."""
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be a finite number ≥ 0 [s], got {dt!r}")
        q = np.asarray(joint_positions, dtype=float)
        if q.shape != (self.twin.n_joints,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions must be {self.twin.n_joints} finite angles "
                             f"[rad], got shape {q.shape}")
        m, d = self.twin.model, self._data
        target = q[self.twin.joints]
        if not self._started:
            d.qpos[:] = self.twin.rest_pose(q)
            mujoco.mj_forward(m, d)
            self._last = target
            self._started = True
        if self.twin.ctrl_velocity is not None:
            d.ctrl[self.twin.ctrl_velocity] = 0.0
        self._pending += dt
        n = int(self._pending / TIMESTEP + 1e-9)
        # The devices moved from the last sample to this one: ramp the targets over the
        # steps rather than jump (a caller starved of CPU may sample rarely).
        for i in range(1, n + 1):
            d.ctrl[self.twin.ctrl_position] = self._last + (target - self._last) * (i / n)
            mujoco.mj_step(m, d)
        self._pending -= n * TIMESTEP
        d.ctrl[self.twin.ctrl_position] = target
        self._last = target
        self._state = self._read()
        return self._state

    def push(self, velocity: tuple[float, float, float]) -> None:
        """Add ``velocity`` [m/s, world frame] to the trunk at once (see
        :meth:`sim_stub.twin.batch.TwinBatch.push`); takes effect from the next step."""
        v = np.asarray(velocity, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"a push is a finite (vx, vy, vz) [m/s], got {velocity!r}")
        self._data.qvel[:3] += v

    def _read(self) -> BodyState:
        d = self._data
        quat = d.qpos[3:7]
        roll, pitch, yaw = (float(v) for v in attitude(quat))
        self._fell = self._fell or bool(fallen(self.twin, d.qpos))
        touching: set[int] = set()
        if d.ncon:
            touching = set(d.contact.geom[: d.ncon].ravel().tolist())
        return BodyState(
            float(d.qpos[0]), float(d.qpos[1]), float(d.qpos[2]), roll, pitch, yaw,
            float(forward_speed(quat, d.qvel[:3])),
            tuple(int(g) in touching for g in self.twin.foot_geoms),
        )
