"""Joint buses for the loop: each driver adapted to :class:`~firmware_host.hardware.JointBus`.

``open_hardware`` turns a robot description into open, armed devices. Opening may block
(MIT motors are armed with their safe enable sequence); after it returns, nothing here
blocks until ``close``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import can
import numpy as np
import numpy.typing as npt

from drivers.errors import DeviceError, DeviceNotAvailableError
from drivers.imu.reader import ImuReader
from drivers.lx224.bus import LX224Bus, serve_until
from drivers.lx224.joints import ServoJoint
from drivers.mit_can.driver import MitCanDriver
from drivers.mit_can.models import MotorJoint
from firmware_host.description.model import BusDescription, JointDescription, RobotDescription
from firmware_host.hardware import Hardware, JointBus, PoseSource

FloatArray = npt.NDArray[np.float64]

# Consecutive unanswered reads before an LX-224HV servo counts as not responding; with the
# time condition in ``LxJointBus.lost`` this keeps a brief CPU stall from reading as a fault.
LX_MISS_LIMIT = 3


def _placement(
    bus: BusDescription, joints: Sequence[tuple[int, JointDescription]]
) -> tuple[str, npt.NDArray[np.intp], tuple[str, ...]]:
    """A bus's name, where its joints sit in the description's joint vector, their names."""
    indices = np.array([i for i, _ in joints], dtype=np.intp)
    return bus.name, indices, tuple(j.name for _, j in joints)


class MitJointBus:
    """MIT-protocol motors on one CAN bus (drivers.mit_can), armed at construction."""

    def __init__(
        self,
        bus: BusDescription,
        joints: Sequence[tuple[int, JointDescription]],
        can_bus: can.BusABC,
        silent_ticks: int,
        enable_timeout: float = 1.0,
    ) -> None:
        self.name, self.indices, self.joint_names = _placement(bus, joints)
        motors = [
            MotorJoint(
                can_id=j.device_id,
                name=j.name,
                lower=j.lower,
                upper=j.upper,
                kp=j.kp,
                kd=j.kd,
                model=j.motor_model,
                sign=j.sign,
                zero_offset=j.zero_offset,
                reply_length=j.reply_length,
            )
            for _, j in joints
        ]
        self._lower = np.array([j.lower for _, j in joints])
        self._upper = np.array([j.upper for _, j in joints])
        self._can = can_bus
        self.driver = MitCanDriver(can_bus, motors, name=bus.name)
        self._zeros = np.zeros(len(motors))
        self._limp = False
        self._silent_ticks = silent_ticks
        self.driver.enable(timeout=enable_timeout)

    def collect(self, now: float) -> None:
        self.driver.collect(now)

    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None:
        if self._limp:
            self.write_passive(now)
        else:
            self.driver.send(position, velocity, now)

    def write_passive(self, now: float) -> None:
        hold = np.clip(np.nan_to_num(self.positions, nan=0.0), self._lower, self._upper)
        if self._limp:
            self.driver.send(hold, self._zeros, now, kp=0.0, kd=0.0)
        else:
            self.driver.send(hold, self._zeros, now)

    def load(self) -> None:
        self._limp = False

    def unload(self) -> None:
        self._limp = True

    @property
    def positions(self) -> FloatArray:
        return self.driver.positions

    def last_seen(self) -> FloatArray:
        return np.array(
            [-np.inf if m.last_reply is None else m.last_reply for m in self.driver.health.motors]
        )

    def lost(self) -> list[str]:
        health = self.driver.health
        if health.bus.bus_off:
            return [f"{m.name} (bus {self.name} off)" for m in health.motors]
        return [
            m.name
            for m in health.motors
            if m.last_reply is None or m.consecutive_silent >= self._silent_ticks
        ]

    def close(self) -> None:
        try:
            if self.driver.enabled:
                self.driver.disable()
        except DeviceError:
            pass  # the motors' own CAN timeout disarms them when frames stop
        finally:
            self._can.shutdown()


def _open_can(bus: BusDescription) -> can.BusABC:
    kwargs: dict[str, Any] = dict(bus.options)
    if bus.interface != "socketcand":
        kwargs.setdefault("bitrate", bus.bitrate)
    try:
        return can.Bus(interface=bus.interface, channel=bus.channel, **kwargs)
    except (can.CanError, OSError, ValueError) as err:
        raise DeviceNotAvailableError(
            f"bus {bus.name}: cannot open CAN {bus.interface}:{bus.channel}: {err}"
        ) from err


def open_hardware(description: RobotDescription, pose_source: PoseSource | None = None
                  ) -> Hardware:
    """Open every bus and the IMU of ``description``; close what was opened on failure.
    ``pose_source``: where the body is in the world, if anything knows (``gaitd sim``)."""
    opened: list[JointBus] = []
    imu: ImuReader | None = None
    try:
        for bus in description.buses:
            joints = [(i, j) for i, j in enumerate(description.joints) if j.bus == bus.name]
            if bus.type == "mit_can":
                can_bus = _open_can(bus)
                try:
                    opened.append(
                        MitJointBus(bus, joints, can_bus, description.faults.silent_ticks_to_estop)
                    )
                except BaseException:
                    can_bus.shutdown()
                    raise
            else:
                opened.append(
                    _open_lx224(
                        bus, joints, description.rate_hz, description.faults.silent_ticks_to_estop
                    )
                )
        if description.imu is not None:
            d = description.imu
            imu = ImuReader(
                d.port,
                protocol=d.protocol,
                baud=d.baud,
                mounting=d.mounting,
                stale_after=d.stale_after,
            )
        lx = [bus.driver for bus in opened if isinstance(bus, LxJointBus)]
        serve = (lambda deadline: serve_until(lx, deadline)) if lx else None
        return Hardware(description, opened, imu, serve, pose_source)
    except BaseException:
        for joint_bus in opened:
            joint_bus.close()
        if imu is not None:
            imu.close()
        raise


def _open_lx224(
    bus: BusDescription,
    joints: Sequence[tuple[int, JointDescription]],
    rate_hz: float,
    silent_ticks: int,
) -> LxJointBus:
    return LxJointBus(bus, joints, tick_period=1.0 / rate_hz, silent_ticks=silent_ticks)


class LxJointBus:
    """LX-224HV servos on one serial port (drivers.lx224)."""

    def __init__(
        self,
        bus: BusDescription,
        joints: Sequence[tuple[int, JointDescription]],
        tick_period: float,
        silent_ticks: int,
    ) -> None:
        self.name, self.indices, self.joint_names = _placement(bus, joints)
        self._now = 0.0
        self._silent_s = silent_ticks * tick_period
        servos = [
            ServoJoint(
                servo_id=j.device_id,
                name=j.name,
                center_units=j.center_units,
                direction=j.sign,
                lower=j.lower,
                upper=j.upper,
            )
            for _, j in joints
        ]
        echo = {"auto": "auto", "on": True, "off": False}[bus.echo]
        self.driver = LX224Bus(
            bus.port,
            servos,
            baud=bus.baud,
            echo=echo,  # type: ignore[arg-type]
            tick_period=tick_period,
            miss_limit=LX_MISS_LIMIT,
        )

    def collect(self, now: float) -> None:
        self._now = now
        self.driver.collect(now)

    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None:
        self.driver.write(position, now)

    def write_passive(self, now: float) -> None:
        self.driver.read_only(now)

    def load(self) -> None:
        self.driver.load_all()

    def unload(self) -> None:
        self.driver.unload_all()

    @property
    def positions(self) -> FloatArray:
        return self.driver.positions

    def last_seen(self) -> FloatArray:
        return np.array([h.last_seen for h in self.driver.health])

    def lost(self) -> list[str]:
        if self.driver.transport_error is not None:
            return [
                f"{n} (port {self.driver.url}: {self.driver.transport_error})"
                for n in self.joint_names
            ]
        # Round-robin reads visit each servo only every few ticks at high rates, so a servo
        # counts as lost by time: silent for ``silent_ticks`` ticks after having answered.
        return [
            h.name
            for h in self.driver.health
            if h.replies > 0 and not h.responding and self._now - h.last_seen > self._silent_s
        ]

    def close(self) -> None:
        self.driver.close()
