"""The robot's hardware as the loop sees it: joint buses and an IMU behind one facade.

The service calls :class:`Hardware` once per tick stage (collect, write) and never blocks
on a device; device faults come back as status values (:meth:`Hardware.lost_joints`,
:meth:`Hardware.imu_fault`) that the fault policy reads. Blocking sequences happen only
outside the tick: :meth:`Hardware.arm` (every bus type on the same step, once init has
read every position) and :meth:`Hardware.close`.

One rule decides that a joint is lost, whatever its bus (issue 11 item 7): it has answered
before, and a request to it has gone unanswered for longer than the description's
``[faults] silent_seconds_to_estop``. Time, not ticks or missed reads, because the buses
ask at different cadences (an MIT motor every tick, an LX-224HV servo on its turn of a
round robin); counted from the request, not from the latest reply, so that a host that
stalled or blocked (arming another bus), and so asked nobody, does not blame the devices.
Joints that never answered are init's to report (``Service``, ``INIT_TIMEOUT_S``).

Joint vectors are in the description's joint order, in joint radians.

An optional :class:`PoseSource` says where the body is in the world. A robot has none
(its IMU gives attitude only, and gaitd estimates no position); ``gaitd sim`` hands in the
simulated world's ground truth (``firmware_host.simulation``), which the recording then
carries as ``/tf`` world → base_link. The pose never reaches the controller.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from types import TracebackType
from typing import Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from controllers.locomotion import Attitude
from drivers.errors import DeviceError
from drivers.imu.reader import ImuReader
from firmware_host.description.model import RobotDescription

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DeviceFault:
    """Why one joint (or the IMU, named ``imu``) cannot be trusted now."""

    joint: str
    reason: str

    def __str__(self) -> str:
        return f"{self.joint}: {self.reason}"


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


class BusSilence(NamedTuple):
    """What the silence rule reads of one bus, from one look at its driver's health."""

    last_seen: FloatArray  # per joint, time of the latest reply [s]; -inf or NaN: never
    waiting_since: FloatArray  # per joint, the oldest request unanswered since; NaN: none
    third_last_seen: FloatArray  # per joint, time of the third-latest reply; -inf, NaN: none
    fault: str | None  # the whole bus is gone, and why


class JointHealth(NamedTuple):
    """One joint as its driver last saw it: for the operator's eyes, not the fault rule."""

    temperature_c: float | None  # None: the device has not said (or cannot)
    voltage_v: float | None
    missed: int  # replies missed since the bus opened
    responding: bool


class JointBus(Protocol):
    """One bus of joints, adapted to what the loop needs (see ``firmware_host.buses``)."""

    name: str
    indices: npt.NDArray[np.intp]  # positions of its joints in the description order
    joint_names: tuple[str, ...]

    def collect(self, now: float) -> None: ...
    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None: ...
    def write_passive(self, now: float) -> None: ...
    def arm(self) -> None: ...
    def unload(self) -> None: ...
    @property
    def positions(self) -> FloatArray: ...
    def last_seen(self) -> FloatArray: ...  # per joint, time of the latest reply [s]
    def silence(self) -> BusSilence: ...
    def health(self) -> list[JointHealth]: ...  # per joint, in bus order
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
        self._silent_s = description.faults.silent_seconds_to_estop
        self._now = -np.inf

    # ---------------------------------------------------------------- the tick
    def serve(self, deadline: float) -> None:
        """Between ticks: keep the buses' read round trips going until ``deadline`` [s]."""
        if self._serve is not None:
            self._serve(deadline)

    def collect(self, now: float) -> None:
        """docs/design.md §2 step 1: drain every receive buffer without blocking."""
        self._now = now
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
        """docs/design.md §2 step 5: one batch of commands per bus."""
        for bus in self.buses:
            bus.write(position[bus.indices], velocity[bus.indices], now)

    def write_passive(self, now: float) -> None:
        """Keep reading without commanding motion: joints hold where they are, or stay
        limp after :meth:`unload` (MIT motors keep getting frames, so their watchdogs and
        replies keep going)."""
        for bus in self.buses:
            bus.write_passive(now)

    def arm(
        self, keepalive: Callable[[], object] = lambda: None, every: float = 0.05
    ) -> list[DeviceFault]:
        """Give every joint torque: MIT motors run their enable sequence (blocking, gains
        ramped up at the measured positions), LX-224HV servos are loaded. Outside the
        tick, once every position is known. Returns the buses that refused, and why.

        The buses share nothing, so they arm side by side, one thread each, while the
        calling thread runs ``keepalive()`` every ``every`` s (the systemd watchdog)."""
        failed = []
        with ThreadPoolExecutor(max(1, len(self.buses)), thread_name_prefix="gaitd-arm") as pool:
            arming = {pool.submit(bus.arm): bus for bus in self.buses}
            pending = set(arming)
            while pending:
                keepalive()
                _, pending = wait(pending, timeout=every)
            keepalive()
        for future, bus in arming.items():
            err = future.exception()
            if isinstance(err, DeviceError):
                failed.append(DeviceFault(bus.name, f"not armed: {err}"))
            elif err is not None:
                raise err
        for bus in self.buses:
            fresh = bus.positions
            known = np.isfinite(fresh)
            self._positions[bus.indices[known]] = fresh[known]
        return failed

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

    def lost_joints(self) -> list[DeviceFault]:
        """The joints lost as of the last :meth:`collect` (the rule in the module docstring),
        and every joint of a bus that is gone."""
        lost = []
        for bus in self.buses:
            seen, waiting, _, gone = bus.silence()
            if gone is not None:
                lost += [DeviceFault(name, gone) for name in bus.joint_names]
                continue
            answered = np.isfinite(seen)
            waited = self._now - waiting  # NaN: nothing outstanding
            for name, ever, silent_for in zip(bus.joint_names, answered, waited, strict=True):
                if ever and silent_for > self._silent_s:
                    lost.append(DeviceFault(name, f"no reply for {silent_for:.3f} s"))
        return lost

    def bus_kept_answering_others(self, joint: str) -> bool:
        """True when, as of the last :meth:`collect`, another joint on ``joint``'s bus had
        three replies since ``joint``'s oldest unanswered request: then the device side ran
        and skipped ``joint``, however loaded the host.

        A device side serves its bus's requests in the order they were sent, and each round
        of requests (a tick on CAN, a position sweep on LX-224HV) asks every joint in the
        same order, so between a neighbour's replies to two rounds it answers ``joint``'s
        request of the later round. A starved device that answers its backlog late, even
        stalling in the middle of a tick's requests, gives a neighbour at most one reply
        more than ``joint``; three leave no doubt. Comparing reply *times* with the
        request's is not enough: a late reply answers an old request.
        """
        for bus in self.buses:
            if joint not in bus.joint_names:
                continue
            silence = bus.silence()
            mine = bus.joint_names.index(joint)
            others = np.delete(silence.third_last_seen, mine)
            return bool(np.any(others > silence.waiting_since[mine]))
        raise KeyError(joint)

    def imu_fault(self) -> DeviceFault | None:
        """Why the last :meth:`collect` had no fresh attitude, worded like a joint's fault;
        None when it had one (or there is no IMU)."""
        if self.imu is None or self._attitude is not None:
            return None
        if self.imu.fault is not None:
            return DeviceFault("imu", self.imu.fault)
        reading = self.imu.attitude
        if reading is None:
            return DeviceFault("imu", "no attitude yet")
        return DeviceFault("imu", f"no attitude for {self._now - reading.timestamp:.3f} s")

    def attitude(self) -> Attitude | None:
        """Body attitude for the feedback as of the last :meth:`collect`, or ``None`` when
        there was no fresh IMU reading."""
        return self._attitude

    def pose(self) -> Pose | None:
        """The body's pose in the world as of the last :meth:`collect`; None without a
        pose source (a robot) or before its first pose."""
        return self._pose

    # ---------------------------------------------------------------- life cycle
    def joint_health(self) -> dict[str, list[Any]]:
        """Every joint's :class:`JointHealth`, in the description's joint order, as lists
        by field (``name``, ``temperature_c``, ...): the ``telemetry/health`` payload."""
        by_joint: list[JointHealth | None] = [None] * self.n_joints
        for bus in self.buses:
            for index, health in zip(bus.indices, bus.health(), strict=True):
                by_joint[int(index)] = health
        joints = [h if h is not None else JointHealth(None, None, 0, False) for h in by_joint]
        return {"name": [j.name for j in self.description.joints],
                **{field: [getattr(h, field) for h in joints] for field in JointHealth._fields}}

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
