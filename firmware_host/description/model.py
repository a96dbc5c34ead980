"""The resolved robot description: what a TOML file says, validated and typed.

Units: angles in radians, times in seconds, rates in hertz, baud and bit rates in bit/s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from controllers.layout import Position, Role, Side
from sim_stub.geometry import Body, Servo

BusType = Literal["lx224", "mit_can"]
EstopAction = Literal["hold", "unload"]


@dataclass(frozen=True)
class LegDescription:
    name: str
    side: Side
    position: Position


@dataclass(frozen=True)
class JointDescription:
    """One joint and the device that moves it.

    ``neutral``, ``direction`` and ``scale`` are the controller's joint scaling (docs/design.md §3:
    target = neutral + direction·scale·signal); ``sign`` is how the device is mounted
    (joint radians → device radians) and belongs to the driver.
    """

    name: str
    leg: str
    role: Role
    bus: str
    device_id: int
    neutral: float
    direction: float
    scale: float
    lower: float
    upper: float
    max_speed: float
    sign: int = 1
    rest: float = 0.0  # pose of ``rest`` (body lowered) [rad]; the loader defaults it to neutral
    center_units: int = 500  # LX-224HV: position units at joint angle 0
    motor_model: str = "AK80-9"  # MIT CAN: entry of the motor-model table
    kp: float = 0.0  # MIT CAN: position gain in walking [N·m/rad]
    kd: float = 0.0  # MIT CAN: damping gain [N·m·s/rad]
    zero_offset: float = 0.0  # MIT CAN: joint angle at the motor's zero [rad]
    reply_length: int = 8  # MIT CAN: 6- or 8-byte reply frames


@dataclass(frozen=True)
class BusDescription:
    name: str
    type: BusType
    port: str = ""  # lx224: device path or pyserial URL
    baud: int = 115200  # lx224
    echo: Literal["auto", "on", "off"] = "auto"  # lx224: adapter hears its own bytes
    interface: str = "socketcan"  # mit_can: python-can interface
    channel: str = ""  # mit_can: python-can channel
    bitrate: int = 1_000_000  # mit_can
    options: tuple[tuple[str, str | int | bool], ...] = ()  # mit_can: more can.Bus kwargs


@dataclass(frozen=True)
class ImuDescription:
    protocol: Literal["witmotion", "bno08x-rvc"]
    port: str
    baud: int
    mounting: tuple[float, float, float]  # roll, pitch, yaw of the sensor on the body
    stale_after: float


@dataclass(frozen=True)
class FeedbackDescription:
    """Vestibular feedback gains of Eq. 12 for one gait (overrides the preset's Table IV)."""

    kp: float
    kr: float
    ky: float


@dataclass(frozen=True)
class FaultPolicy:
    """What the service does when a device misbehaves (issue 5, fault policy)."""

    # A joint that has been asked and has not answered for this long is lost [s]; the same
    # rule for every bus type, whatever its read schedule (firmware_host.hardware).
    silent_seconds_to_estop: float = 0.1
    estop_action: EstopAction = "hold"
    overrun_burst: int = 5  # overruns within one second that raise a warning


@dataclass(frozen=True)
class RealtimeDescription:
    priority: int | None = None  # SCHED_FIFO priority, None = leave the scheduler alone
    lock_memory: bool = True
    freeze_gc: bool = True


@dataclass(frozen=True)
class RecordingDescription:
    enabled: bool = True
    directory: str = "/var/lib/gaitd/recordings"
    rotate_megabytes: float = 256.0
    rotate_minutes: float = 30.0


@dataclass(frozen=True)
class RobotDescription:
    robot_id: str
    kind: Literal["hexapod", "quadruped"]
    rate_hz: float
    default_gait: str
    standup_seconds: float
    legs: tuple[LegDescription, ...]
    joints: tuple[JointDescription, ...]
    buses: tuple[BusDescription, ...]
    imu: ImuDescription | None
    feedback: tuple[tuple[str, FeedbackDescription], ...] = ()  # gait → gains override
    faults: FaultPolicy = field(default_factory=FaultPolicy)
    realtime: RealtimeDescription = field(default_factory=RealtimeDescription)
    zenoh: Mapping[str, Any] = field(default_factory=dict)  # see firmware_host.link.config
    recording: RecordingDescription = field(default_factory=RecordingDescription)
    source: str = ""  # the file it came from
    text: str = ""  # the TOML text itself (stored in recordings)
    # [geometry], [trunk], [actuator] (firmware_host.description.body); None: the paper's
    # robot of this kind
    body: Body | None = None
    servo: Servo | None = None  # the LX-224HV model of a robot with serial servos

    def joints_on(self, bus: str) -> tuple[JointDescription, ...]:
        return tuple(j for j in self.joints if j.bus == bus)
