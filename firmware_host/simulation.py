"""``gaitd sim``'s devices: a simulated robot in its own process, reached over real transports.

:class:`SimulatedRobot` starts :func:`sim_stub.world.serve_world` in a spawned process
(spawned, not forked: the service process may already hold Zenoh's threads), learns where
its devices are (pty paths, a socketcand port on 127.0.0.1), and rewrites the description's
buses and IMU to point there. The service then opens them with the same drivers it uses on
the robot.

The simulated devices stand in for hardware that keeps its own time, so they must not be
starved by whatever else the host runs (issue 11): the world process runs in a process
group of its own (Ctrl-C reaches the service, which walks the robot down and then stops
the world, :mod:`firmware_host.childproc`) and, where permitted, at SCHED_FIFO one below
the control loop's priority (or a negative nice value: :func:`~firmware_host.realtime.
raise_priority`); :attr:`SimulatedRobot.device_priority` says what it got.

The world also knows what no device tells: where the body really is. It sends that on a
side channel (:mod:`sim_stub.pose`), which :attr:`SimulatedRobot.ground_truth` reads as
the hardware's optional pose source (``firmware_host.hardware.PoseSource``): the recording
carries it as ``/tf`` world → base_link, and the summary adds the distance walked and
whether the body fell. ``gaitd run`` has no such source: its ``/tf`` is attitude only.
"""

from __future__ import annotations

import math
import multiprocessing
from dataclasses import replace
from types import TracebackType
from typing import Any, Literal

from firmware_host.childproc import start_detached
from firmware_host.description.body import pd_joint
from firmware_host.description.model import BusDescription, RobotDescription
from firmware_host.hardware import Pose
from firmware_host.realtime import priority_of
from sim_stub.geometry import LegJoints
from sim_stub.pose import PoseReceiver, pose_channel
from sim_stub.world import SimBus, SimJoint, WorldSpec, serve_world

PlantKind = Literal["kinematic", "mujoco"]  # the body: kinematic, or the MuJoCo twin

# Where the simulated joints are at power-up, as a fraction of the way from the stand pose
# to the lower joint limit: the robot lies folded, so stand-up has somewhere to come from.
POWER_UP_FOLD = 0.3
_START_TIMEOUT_S = 30.0
_REQUEST_TIMEOUT_S = 10.0


class SimulationError(RuntimeError):
    """The simulated robot failed to start or to answer."""


def world_spec(
    description: RobotDescription, terrain: str = "flat", plant: PlantKind = "kinematic"
) -> WorldSpec:
    """The simulated counterpart of every device in ``description``, on ``terrain``,
    with a kinematic body or the MuJoCo twin (``plant``)."""
    index = {j.name: i for i, j in enumerate(description.joints)}
    buses = []
    for bus in description.buses:
        joints = tuple(
            SimJoint(
                index=index[j.name],
                device_id=j.device_id,
                sign=j.sign,
                center_units=j.center_units,
                zero_offset=j.zero_offset,
                motor_model=j.motor_model,
                reply_length=j.reply_length,
                initial=j.neutral + POWER_UP_FOLD * (j.lower - j.neutral),
            )
            for j in description.joints_on(bus.name)
        )
        buses.append(SimBus(bus.name, bus.type, joints, bus.baud))
    legs = []
    for leg in description.legs:
        by_role = {j.role: (index[j.name], j) for j in description.joints if j.leg == leg.name}
        roles = [r for r in ("thigh", "knee", "ankle") if r in by_role]
        legs.append(
            LegJoints(
                name=leg.name,
                side=leg.side,
                position=leg.position,
                thigh=by_role["thigh"][0],
                knee=by_role["knee"][0],
                ankle=by_role["ankle"][0] if "ankle" in by_role else None,
                neutral=tuple(by_role[r][1].neutral for r in roles),
                direction=tuple(by_role[r][1].direction for r in roles),
            )
        )
    return WorldSpec(
        kind=description.kind,
        buses=tuple(buses),
        legs=tuple(legs),
        imu_protocol=description.imu.protocol if description.imu else None,
        imu_mounting=description.imu.mounting if description.imu else (0.0, 0.0, 0.0),
        terrain=terrain,
        n_joints=len(description.joints),
        plant=plant,
        # The twin takes a new command and shows a new attitude every 2 ms physics step, as
        # a motor and the body do at once: at 200 Hz the sim alone would add 5 ms to the
        # loop that the feedback gains see (docs/twin.md).
        plant_rate_hz=500.0 if plant == "mujoco" else 200.0,
        history_every=5 if plant == "mujoco" else 2,
        joint_limits=tuple((j.lower, j.upper) for j in description.joints),
        body=description.body,
        actuator=description.servo
        if description.servo is not None
        else tuple((index[j.name], pd_joint(j)) for j in description.joints if j.role != "hip"),
    )


def device_priority(description: RobotDescription) -> int:
    """SCHED_FIFO priority for the simulated devices: one below the control loop's, so the
    loop always comes first (a device process that spins must not starve it: one at the
    loop's priority + 1 froze a loop for 95 s on a loaded host), and above every normally
    scheduled process (at least 1, also when the loop is not real-time)."""
    return max(1, (description.realtime.priority or 0) - 1)


class GroundTruth:
    """The simulated world's true trunk pose: a :class:`~firmware_host.hardware.PoseSource`.

    :meth:`read` drains the side channel without blocking. :attr:`distance` is how far the
    trunk got, in a straight line over the ground (x, y), from the first pose the world
    sent (at power-up) to the newest one read; :attr:`fell` is the world's verdict, latched
    (the twin: trunk tilted more than 60° from upright or its origin below 45 % of the
    stand height above the ground, ``sim_stub.twin.model.fallen``; the kinematic body
    cannot fall), up to :meth:`stop_watching_for_falls`.
    """

    def __init__(self, receiver: PoseReceiver) -> None:
        self._receiver = receiver
        self._verdict: bool | None = None

    def read(self) -> Pose | None:
        p = self._receiver.latest()
        return None if p is None else Pose(p.x, p.y, p.z, p.roll, p.pitch, p.yaw)

    @property
    def distance(self) -> float:
        """[m], 0 before two poses have arrived."""
        first, last = self._receiver.first, self._receiver.latest()
        if first is None or last is None:
            return 0.0
        return math.hypot(last.x - first.x, last.y - first.y)

    @property
    def fell(self) -> bool:
        if self._verdict is not None:
            return self._verdict
        last = self._receiver.latest()
        return last is not None and last.fell

    def stop_watching_for_falls(self) -> None:
        """Keep :attr:`fell` as it is now: the robot is about to lower itself on purpose
        (the walk-down's rest pose puts the hexapod's belly on the ground, below the
        fall height), and that is no fall. Later calls change nothing."""
        if self._verdict is None:
            self._verdict = self.fell

    def close(self) -> None:
        self._receiver.close()


class SimulatedRobot:
    """A running simulated robot in a child process; a context manager."""

    def __init__(
        self, description: RobotDescription, terrain: str = "flat", plant: PlantKind = "kinematic"
    ) -> None:
        self._conn, child = multiprocessing.Pipe()
        world_end, reader_end = pose_channel()
        self.ground_truth = GroundTruth(PoseReceiver(reader_end))
        try:
            self._process = start_detached(
                serve_world,
                (world_spec(description, terrain, plant), child, world_end),
                name="gaitd-sim-world",
                priority=device_priority(description),
            )
        finally:
            child.close()
            world_end.close()
        if not self._conn.poll(_START_TIMEOUT_S):
            self.close()
            raise SimulationError("the simulated robot did not start in time")
        status, value = self._conn.recv()
        if status != "ok":
            self.close()
            raise SimulationError(f"the simulated robot failed to start: {value}")
        self.endpoints: dict[str, dict[str, Any]] = value
        self.description = self._rewire(description)

    @property
    def device_pids(self) -> tuple[int, ...]:
        """The processes that simulate the devices (one, the world)."""
        return () if self._process.pid is None else (self._process.pid,)

    @property
    def device_priority(self) -> str:
        """How the device threads are scheduled: ``SCHED_FIFO 79``, ``nice -10``, ``normal``."""
        assert self._process.pid is not None
        return priority_of(self._process.pid)

    def _rewire(self, description: RobotDescription) -> RobotDescription:
        buses = []
        for bus in description.buses:
            ep = self.endpoints[bus.name]
            if bus.type == "lx224":
                buses.append(replace(bus, port=ep["port"], echo="off"))
            else:
                buses.append(_socketcand(bus, ep))
        imu = description.imu
        if imu is not None:
            imu = replace(imu, port=self.endpoints["imu"]["port"])
        return replace(description, buses=tuple(buses), imu=imu)

    def request(self, op: str, **kwargs: Any) -> Any:
        """Ask the world process: ``positions``, ``body``, ``history``, ``stalls`` (when
        the host starved its plant: (monotonic s, length s), ``sim_stub.world.STALL_S`` or
        longer), ``inject``, ``push``."""
        self._conn.send((op, kwargs))
        if not self._conn.poll(_REQUEST_TIMEOUT_S):
            raise SimulationError(f"the simulated robot did not answer {op!r}")
        status, value = self._conn.recv()
        if status != "ok":
            raise SimulationError(value)
        return value

    def close(self) -> None:
        if self._process.is_alive():
            try:
                self._conn.send(("stop", {}))
                self._conn.poll(_REQUEST_TIMEOUT_S)
            except (BrokenPipeError, OSError):
                pass
            self._process.join(_REQUEST_TIMEOUT_S)
            if self._process.is_alive():
                self._process.kill()
                self._process.join()
        self._conn.close()
        self.ground_truth.close()

    def __enter__(self) -> SimulatedRobot:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _socketcand(bus: BusDescription, ep: dict[str, Any]) -> BusDescription:
    options = tuple(sorted(ep["options"].items()))
    return replace(bus, interface=ep["interface"], channel=ep["channel"], options=options)
