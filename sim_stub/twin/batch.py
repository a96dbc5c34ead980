"""Many copies of one twin stepped in lock-step: the physics half of a closed-loop batch.

:class:`TwinBatch` keeps one ``MjData`` per row (``mujoco.batch.Batch`` with
``persistent=True``) and advances all rows together on a thread pool — MuJoCo steps them
in C with the GIL released, so ``threads`` cores share the work — while the caller runs
its controller for every row between calls. MuJoCo's batch gives results bit-identical
to stepping each row alone, whatever the thread count, so a batch is deterministic.

Each :meth:`~TwinBatch.step` takes the joint targets of every row (the robot's joint
vector, (batch, n_joints) [rad] and optionally [rad/s] for PD drives), holds them for
``nstep`` physics steps of 2 ms, and updates the per-row fall flags.
"""

from __future__ import annotations

import os

import mujoco
import mujoco.batch
import numpy as np
import numpy.typing as npt

from sim_stub.twin.model import TIMESTEP, TwinModel, attitude, fallen, forward_speed

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class TwinBatch:
    """``batch`` copies of ``twin`` (module docstring); ``threads`` defaults to the CPUs."""

    def __init__(self, twin: TwinModel, batch: int, threads: int | None = None) -> None:
        if not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch must be a positive integer, got {batch!r}")
        cpus = os.cpu_count() or 1
        threads = min(cpus, batch) if threads is None else threads
        if not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        self.twin, self.batch = twin, batch
        self._sims = mujoco.batch.Batch(twin.model, nsim=batch, nthread=threads,
                                        persistent=True)
        self._qpos = self._sims.bind("qpos")
        self._qvel = self._sims.bind("qvel")
        self._ctrl = self._sims.bind("ctrl")
        self._time = self._sims.bind("time")
        self._fell = np.zeros(batch, dtype=bool)

    def reset(self, joint_positions: FloatArray) -> None:
        """Every row at rest on the ground in the pose ``joint_positions`` [rad]
        (:meth:`TwinModel.rest_pose`), targets at that pose, time zero."""
        pose = self.twin.rest_pose(joint_positions)
        self._sims.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[...] = pose
        self._qvel[...] = 0.0
        self._ctrl[...] = 0.0
        self._ctrl[:, self.twin.ctrl_position] = pose[self.twin.qpos]
        self._sims.forward()
        self._fell[...] = False

    def step(self, nstep: int, position: FloatArray, velocity: FloatArray | None = None) -> None:
        """Hold joint targets ``position`` [rad] (and ``velocity`` [rad/s], used by PD
        drives), both (batch, n_joints), for ``nstep`` physics steps."""
        shape = (self.batch, self.twin.n_joints)
        if not isinstance(nstep, int) or nstep < 1:
            raise ValueError(f"nstep must be a positive integer, got {nstep!r}")
        position = np.asarray(position, dtype=float)
        if position.shape != shape or not np.all(np.isfinite(position)):
            raise ValueError(f"position targets must be finite, shape {shape}, "
                             f"got {position.shape}")
        if velocity is not None:
            velocity = np.asarray(velocity, dtype=float)
            if velocity.shape != shape or not np.all(np.isfinite(velocity)):
                raise ValueError(f"velocity targets must be finite, shape {shape}, "
                                 f"got {velocity.shape}")
        self._ctrl[:, self.twin.ctrl_position] = position[:, self.twin.joints]
        if self.twin.ctrl_velocity is not None:
            self._ctrl[:, self.twin.ctrl_velocity] = (
                0.0 if velocity is None else velocity[:, self.twin.joints])
        self._sims.step(nstep=nstep)
        self._fell |= fallen(self.twin, self._qpos)

    def push(self, velocity: FloatArray) -> None:
        """Push every row: add ``velocity`` (batch, 3) [m/s, world frame] to its trunk's
        linear velocity at once. The legs move with the trunk, so the whole robot gains
        that velocity: an impulse of the robot's total mass times ``velocity``."""
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (self.batch, 3) or not np.all(np.isfinite(velocity)):
            raise ValueError(f"a push is a finite velocity change of shape ({self.batch}, 3) "
                             f"[m/s], got {velocity.shape}")
        self._qvel[:, :3] += velocity

    @property
    def time(self) -> float:
        """Simulated time of the rows [s] (they run in lock-step)."""
        return float(self._time[0])

    @property
    def timestep(self) -> float:
        return TIMESTEP

    @property
    def attitude(self) -> FloatArray:
        """Roll, pitch, yaw per row [rad], (batch, 3)."""
        return attitude(self._qpos[:, 3:7])

    @property
    def position(self) -> FloatArray:
        """Trunk position per row [m], (batch, 3)."""
        out: FloatArray = self._qpos[:, :3].copy()
        return out

    @property
    def forward_speed(self) -> FloatArray:
        """Trunk velocity along its own x axis per row [m/s], (batch,)."""
        return forward_speed(self._qpos[:, 3:7], self._qvel[:, :3])

    @property
    def joint_positions(self) -> FloatArray:
        """Driven joint angles per row [rad], (batch, n_joints) (others zero)."""
        q = np.zeros((self.batch, self.twin.n_joints))
        q[:, self.twin.joints] = self._qpos[:, self.twin.qpos]
        return q

    @property
    def fell(self) -> BoolArray:
        """Per row: True once that robot has fallen since the last reset."""
        return self._fell.copy()
