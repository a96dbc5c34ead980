"""The robot's hardware as the loop sees it: joint buses and an IMU behind one facade.

The service calls :class:`Hardware` once per tick stage (collect, write) and never blocks
on a device; device faults come back as status values (:meth:`Hardware.lost_joints`,
:meth:`Hardware.attitude` returning ``None``) that the fault policy reads. Blocking
sequences (arming MIT motors, disarming them) happen only in :meth:`Hardware.open` and
:meth:`Hardware.close`, outside the tick.

Joint vectors are in the description's joint order, in joint radians.

An optional :class:`PoseSource` says where the body is in the world. A robot has none
(its IMU gives attitude only, and gaitd estimates no position); ``gaitd sim`` hands in the
simulated world's ground truth (``firmware_host.simulation``), which the recording then
carries as ``/tf`` world → base_link. The pose never reaches the controller.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol

import numpy as np
import numpy.typing as npt

from controllers.locomotion import Attitude
from drivers.imu.reader import ImuReader
from firmware_host.description.model import RobotDescription

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Pose:
    """The trunk in the world frame: position x, y, z [m] (z up) and Z-Y-X attitude roll,
    pitch, yaw [rad] (pitch > 0 nose down, as the IMU reports it)."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float


class PoseSource(Protocol):
    """Where the body is, from outside the robot (a simulation's ground truth)."""

    def read(self) -> Pose | None:
        """The newest pose, without blocking; None if none has arrived yet."""
        ...


class JointBus(Protocol):
    """One bus of joints, adapted to what the loop needs (see ``firmware_host.buses``)."""

    name: str
    indices: npt.NDArray[np.intp]  # positions of its joints in the description order
    joint_names: tuple[str, ...]

    def collect(self, now: float) -> None: ...
    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None: ...
    def write_passive(self, now: float) -> None: ...
    def load(self) -> None: ...
    def unload(self) -> None: ...
    @property
    def positions(self) -> FloatArray: ...
    def last_seen(self) -> FloatArray: ...
    def lost(self) -> list[str]: ...
    def close(self) -> None: ...


class Hardware:
    """All joint buses and the IMU of one robot."""

    def __init__(
        self,
        description: RobotDescription,
        buses: Sequence[JointBus],
        imu: ImuReader | None,
        serve: Callable[[float], None] | None = None,
        pose_source: PoseSource | None = None,
    ) -> None:
        """``serve(deadline_s)`` answers the buses until the tick deadline (half-duplex
        read round trips, see ``drivers.lx224.bus.serve_until``); None if nothing needs it.
        ``pose_source``: see the module docstring; its owner closes it."""
        self.description = description
        self._serve = serve
        self._pose_source = pose_source
        self._pose: Pose | None = None
        self.buses = tuple(buses)
        self.imu = imu
        self.n_joints = len(description.joints)
        covered = sorted(int(i) for bus in self.buses for i in bus.indices)
        if covered != list(range(self.n_joints)):
            raise ValueError("every joint must be on exactly one bus")
        self._positions = np.full(self.n_joints, np.nan)
        self._attitude: Attitude | None = None

    # ---------------------------------------------------------------- the tick
    def serve(self, deadline: float) -> None:
        """Between ticks: keep the buses' read round trips going until ``deadline`` [s]."""
        if self._serve is not None:
            self._serve(deadline)

    def collect(self, now: float) -> None:
        """DESIGN §2 step 1: drain every receive buffer without blocking."""
        for bus in self.buses:
            bus.collect(now)
            self._positions[bus.indices] = bus.positions
        self._attitude = None
        if self.imu is not None:
            self.imu.poll(now)
            reading = self.imu.attitude
            if reading is not None and not self.imu.is_stale(now):
                self._attitude = Attitude(roll=reading.roll, pitch=reading.pitch, yaw=reading.yaw)
        if self._pose_source is not None:
            self._pose = self._pose_source.read()

    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None:
        """DESIGN §2 step 5: one batch of commands per bus."""
        for bus in self.buses:
            bus.write(position[bus.indices], velocity[bus.indices], now)

    def write_passive(self, now: float) -> None:
        """Keep reading without commanding motion: joints hold where they are, or stay
        limp after :meth:`unload` (MIT motors keep getting frames, so their watchdogs and
        replies keep going)."""
        for bus in self.buses:
            bus.write_passive(now)

    def load(self) -> None:
        for bus in self.buses:
            bus.load()

    def unload(self) -> None:
        for bus in self.buses:
            bus.unload()

    # ---------------------------------------------------------------- status
    @property
    def positions(self) -> FloatArray:
        """Last measured joint angles [rad]; NaN for a joint never heard from."""
        return self._positions.copy()

    def fresh_since(self, t: float) -> bool:
        """True once every joint has reported its position after monotonic time ``t``."""
        seen = np.full(self.n_joints, -np.inf)
        for bus in self.buses:
            seen[bus.indices] = bus.last_seen()
        return bool(np.all(seen >= t)) and bool(np.all(np.isfinite(self._positions)))

    def unseen_since(self, t: float) -> list[str]:
        """Names of the joints with no position report after monotonic time ``t``."""
        return [
            name
            for bus in self.buses
            for name, seen in zip(bus.joint_names, bus.last_seen(), strict=True)
            if not seen >= t
        ]

    def lost_joints(self) -> list[str]:
        return [name for bus in self.buses for name in bus.lost()]

    def attitude(self) -> Attitude | None:
        """Body attitude for the feedback as of the last :meth:`collect`, or ``None`` when
        there was no fresh IMU reading."""
        return self._attitude

    def pose(self) -> Pose | None:
        """The body's pose in the world as of the last :meth:`collect`; None without a
        pose source (a robot) or before its first pose."""
        return self._pose

    # ---------------------------------------------------------------- life cycle
    def close(self) -> None:
        """Disarm and close every device; safe to call twice."""
        for bus in self.buses:
            bus.close()
        if self.imu is not None:
            self.imu.close()
            self.imu = None

    def __enter__(self) -> Hardware:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
