"""Joint buses for the loop: each driver adapted to :class:`~firmware_host.hardware.JointBus`.

``open_hardware`` turns a robot description into open devices that may read but not move:
MIT motors stay in MENU state and LX-224HV servos unloaded until
:meth:`~firmware_host.hardware.Hardware.arm`, which the service calls once init has read
every position (issue 11 item 6). Opening and arming may block; nothing else here does.
"""

from __future__ import annotations

import math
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
from firmware_host.hardware import BusSilence, Hardware, JointBus, JointHealth, PoseSource

FloatArray = npt.NDArray[np.float64]

# How long each step of the MIT enable sequence waits for every motor's reply [s].
MIT_ARM_TIMEOUT_S = 1.0


def motor_joint(j: JointDescription) -> MotorJoint:
    """The MIT driver's view of a described joint; ValueError if the driver refuses it."""
    return MotorJoint(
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


def servo_joint(j: JointDescription) -> ServoJoint:
    """The LX-224HV driver's view of a described joint; ValueError if the driver refuses it."""
    return ServoJoint(
        servo_id=j.device_id,
        name=j.name,
        center_units=j.center_units,
        sign=j.sign,
        lower=j.lower,
        upper=j.upper,
    )


def _placement(
    bus: BusDescription, joints: Sequence[tuple[int, JointDescription]]
) -> tuple[str, npt.NDArray[np.intp], tuple[str, ...]]:
    """A bus's name, where its joints sit in the description's joint vector, their names."""
    indices = np.array([i for i, _ in joints], dtype=np.intp)
    return bus.name, indices, tuple(j.name for _, j in joints)


class MitJointBus:
    """MIT-protocol motors on one CAN bus (drivers.mit_can).

    Disarmed (MENU state) until :meth:`arm`: each tick then only asks for the motors'
    state with zero-gain frames, which move nothing.
    """

    def __init__(
        self,
        bus: BusDescription,
        joints: Sequence[tuple[int, JointDescription]],
        can_bus: can.BusABC,
        arm_timeout: float = MIT_ARM_TIMEOUT_S,
    ) -> None:
        self.name, self.indices, self.joint_names = _placement(bus, joints)
        self._can = can_bus
        self.driver = MitCanDriver(can_bus, [motor_joint(j) for _, j in joints], name=bus.name)
        self._zeros = np.zeros(len(joints))
        self._limp = True  # no walking gains until armed
        self._arm_timeout = arm_timeout

    def collect(self, now: float) -> None:
        self.driver.collect(now)

    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None:
        if self._limp:
            self.write_passive(now)
        else:
            self.driver.send(position, velocity, now)

    def write_passive(self, now: float) -> None:
        if not self.driver.enabled:
            self.driver.poll(now)
            return
        # The driver clamps every position it sends into the joint's limits.
        hold = np.nan_to_num(self.positions, nan=0.0)
        if self._limp:
            self.driver.send(hold, self._zeros, now, kp=0.0, kd=0.0)
        else:
            self.driver.send(hold, self._zeros, now)

    def arm(self) -> None:
        """Enter motor mode with the gains ramped up at the measured positions (blocking);
        motors already in motor mode just take their walking gains again."""
        if not self.driver.enabled:
            self.driver.enable(timeout=self._arm_timeout)
        self._limp = False

    def unload(self) -> None:
        self._limp = True

    @property
    def positions(self) -> FloatArray:
        return self.driver.positions

    def last_seen(self) -> FloatArray:
        return self.driver.reply_times()[0]

    def silence(self) -> BusSilence:
        return BusSilence(
            *self.driver.reply_times(), f"bus {self.name} off" if self.driver.bus_off else None
        )

    def health(self) -> list[JointHealth]:
        """Per motor: its temperature (8-byte replies only); MIT replies carry no voltage."""
        return [
            JointHealth(None if m.temperature is None else float(m.temperature), None,
                        m.missed, m.responding)
            for m in self.driver.health.motors
        ]

    def close(self) -> None:
        try:
            if self.driver.enabled:
                self.driver.disable()
        except DeviceError:
            pass  # the motors' own CAN timeout disarms them when frames stop
        finally:
            self._can.shutdown()


def open_can(bus: BusDescription) -> can.BusABC:
    """The python-can bus the service drives ``bus`` through.

    Over socketcand every CAN frame is a small TCP write. With Nagle's algorithm on
    (python-can's default) a frame waits for the acknowledgement of the one before, which
    a peer delaying its ACKs holds back 40 ms or more: a whole bus goes quiet with the
    loop on time. So ``tcp_tune`` (TCP_NODELAY, TCP_QUICKACK) is on unless the description
    says otherwise.
    """
    kwargs: dict[str, Any] = dict(bus.options)
    if bus.interface == "socketcand":
        kwargs.setdefault("tcp_tune", True)
    else:
        kwargs.setdefault("bitrate", bus.bitrate)
    try:
        return can.Bus(interface=bus.interface, channel=bus.channel, **kwargs)
    except (can.CanError, OSError, ValueError) as err:
        raise DeviceNotAvailableError(
            f"bus {bus.name}: cannot open CAN {bus.interface}:{bus.channel}: {err}"
        ) from err


def open_hardware(description: RobotDescription, pose_source: PoseSource | None = None
                  ) -> Hardware:
    """Open every bus and the IMU of ``description``, disarmed; close what was opened on
    failure. ``pose_source``: where the body is in the world, if anything knows (``gaitd
    sim``)."""
    opened: list[JointBus] = []
    imu: ImuReader | None = None
    try:
        for bus in description.buses:
            joints = [(i, j) for i, j in enumerate(description.joints) if j.bus == bus.name]
            if bus.type == "mit_can":
                can_bus = open_can(bus)
                try:
                    opened.append(MitJointBus(bus, joints, can_bus))
                except BaseException:
                    can_bus.shutdown()
                    raise
            else:
                opened.append(LxJointBus(bus, joints, tick_period=1.0 / description.rate_hz))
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


class LxJointBus:
    """LX-224HV servos on one serial port (drivers.lx224); unloaded until :meth:`arm`."""

    def __init__(
        self,
        bus: BusDescription,
        joints: Sequence[tuple[int, JointDescription]],
        tick_period: float,
    ) -> None:
        self.name, self.indices, self.joint_names = _placement(bus, joints)
        echo = {"auto": "auto", "on": True, "off": False}[bus.echo]
        self.driver = LX224Bus(
            bus.port,
            [servo_joint(j) for _, j in joints],
            baud=bus.baud,
            echo=echo,  # type: ignore[arg-type]
            tick_period=tick_period,
        )

    def collect(self, now: float) -> None:
        self.driver.collect(now)

    def write(self, position: FloatArray, velocity: FloatArray, now: float) -> None:
        self.driver.write(position, now)

    def write_passive(self, now: float) -> None:
        self.driver.read_only(now)

    def arm(self) -> None:
        self.driver.load_all()

    def unload(self) -> None:
        self.driver.unload_all()

    @property
    def positions(self) -> FloatArray:
        return self.driver.positions

    def last_seen(self) -> FloatArray:
        return self.driver.reply_times()[0]

    def silence(self) -> BusSilence:
        error = self.driver.transport_error
        return BusSilence(
            *self.driver.reply_times(),
            None if error is None else f"port {self.driver.url}: {error}",
        )

    def health(self) -> list[JointHealth]:
        """Per servo: temperature and supply as last read (None before), missed replies."""
        return [
            JointHealth(_known(s.temperature_c), _known(s.voltage_mv / 1000.0),
                        s.replies_missed, s.responding)
            for s in self.driver.health
        ]

    def close(self) -> None:
        self.driver.close()


def _known(value: float) -> float | None:
    return None if math.isnan(value) else float(value)
