"""Load and validate a TOML robot description (docs/design.md §5).

Every problem is a :class:`~firmware_host.description.reader.ConfigError` naming the file,
the key and what is allowed; a description that loads is internally consistent (joints
name existing legs and buses, device ids are unique per bus, limits contain the neutral).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from controllers.layout import POSITIONS, ROLES, SIDES
from drivers.lx224.wire import MAX_SERVO_ID
from drivers.mit_can.models import MAX_CAN_ID, MIN_CAN_ID, MODELS
from firmware_host.description.body import motor_limits, read_body, read_servo
from firmware_host.description.model import (
    BusDescription,
    FaultPolicy,
    FeedbackDescription,
    ImuDescription,
    JointDescription,
    LegDescription,
    RealtimeDescription,
    RecordingDescription,
    RobotDescription,
)
from firmware_host.description.reader import ConfigError, TableReader
from firmware_host.description.suggest import toml_value
from firmware_host.link.config import LinkConfig
from firmware_host.link.errors import LinkConfigError

SHIPPED_ROBOTS = ("hexapod", "quadruped")
# Device ids per bus type, as the drivers accept them.
_ID_RANGE = {"lx224": (0, MAX_SERVO_ID), "mit_can": (MIN_CAN_ID, MAX_CAN_ID)}


def shipped_description_path(robot: str) -> Path:
    """Path of a description shipped as package data (``hexapod`` or ``quadruped``)."""
    if robot not in SHIPPED_ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; shipped: {', '.join(SHIPPED_ROBOTS)}")
    return Path(str(resources.files("firmware_host.robots") / f"{robot}.toml"))


def load_description(path: str | Path) -> RobotDescription:
    """Read and validate the description at ``path``."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(file, "", f"cannot read the file: {err.strerror}") from err
    return parse_description(text, file)


def parse_description(text: str, file: str = "<description>") -> RobotDescription:
    """Validate the TOML ``text``; ``file`` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(file, "", f"not valid TOML: {err}") from err
    root = TableReader(data, file)
    robot = root.table("robot")
    robot_id = robot.string("id")
    if not robot_id or not all(c.isalnum() or c in "-_" for c in robot_id):
        raise robot.error("id", f"{robot_id!r} must be non-empty letters, digits, '-' or '_'")
    kind = robot.string("kind", choices=("hexapod", "quadruped"))
    rate_hz = robot.number("rate_hz", lo=1.0, hi=2000.0)
    default_gait = robot.string("default_gait")
    standup = robot.number("standup_seconds", 2.0, lo=0.1, hi=60.0)
    robot.finish()

    legs = tuple(_leg(r) for r in root.tables("legs"))
    _unique(root, "legs", [leg.name for leg in legs])
    buses = tuple(_bus(name, r) for name, r in root.named_tables("buses").items())
    joints = tuple(_joint(r, legs, buses) for r in root.tables("joints"))
    _unique(root, "joints", [j.name for j in joints])
    for bus in buses:
        _unique_ids(file, bus.name, joints)
    for leg in legs:
        if not any(j.leg == leg.name and j.role == "thigh" for j in joints):
            raise ConfigError(file, "joints", f"leg {leg.name!r} has no joint with role 'thigh'")

    imu = _imu(root.table("imu")) if root.has("imu") else None
    feedback = (
        tuple((gait, _feedback(r)) for gait, r in root.named_tables("feedback").items())
        if root.has("feedback")
        else ()
    )
    description = RobotDescription(
        robot_id=robot_id,
        kind=kind,  # type: ignore[arg-type]
        rate_hz=rate_hz,
        default_gait=default_gait,
        standup_seconds=standup,
        legs=legs,
        joints=joints,
        buses=buses,
        imu=imu,
        feedback=feedback,
        faults=_faults(root.table("faults", {}), rate_hz),
        realtime=_realtime(root.table("realtime", {})),
        zenoh=_zenoh(root, robot_id, file),
        recording=_recording(root.table("recording", {})),
        source=file,
        text=text,
        body=read_body(root, kind),
        servo=read_servo(root, any(b.type == "lx224" for b in buses)),
    )
    root.finish()
    return description


def _unique(root: TableReader, key: str, names: list[str]) -> None:
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise root.error(key, f"name {dupes[0]!r} is used twice")


def _unique_ids(file: str, bus: str, joints: tuple[JointDescription, ...]) -> None:
    """Refuse two joints with one device id on ``bus``, naming both (and where they are)."""
    first: dict[int, tuple[int, JointDescription]] = {}
    for index, joint in enumerate(joints):
        if joint.bus != bus:
            continue
        if joint.device_id in first:
            other_index, other = first[joint.device_id]
            raise ConfigError(
                file,
                f"buses.{bus}",
                f"device id {joint.device_id} is used twice: by {other.name!r} "
                f"(joints[{other_index}]) and {joint.name!r} (joints[{index}])",
            )
        first[joint.device_id] = (index, joint)


def _leg(r: TableReader) -> LegDescription:
    leg = LegDescription(
        name=r.string("name"),
        side=r.string("side", choices=SIDES),  # type: ignore[arg-type]
        position=r.string("position", choices=POSITIONS),  # type: ignore[arg-type]
    )
    r.finish()
    return leg


def _bus(name: str, r: TableReader) -> BusDescription:
    kind = r.string("type", choices=("lx224", "mit_can"))
    if kind == "lx224":
        bus = BusDescription(
            name=name,
            type="lx224",
            port=r.string("port"),
            baud=r.integer("baud", 115200, lo=1200, hi=3_000_000),
            echo=r.string("echo", "auto", choices=("auto", "on", "off")),  # type: ignore[arg-type]
        )
    else:
        bus = BusDescription(
            name=name,
            type="mit_can",
            interface=r.string("interface", "socketcan"),
            channel=r.string("channel"),
            bitrate=r.integer("bitrate", 1_000_000, lo=10_000, hi=1_000_000),
            options=_can_options(r.table("options", {})),
        )
    r.finish()
    return bus


def _can_options(r: TableReader) -> tuple[tuple[str, str | int | bool], ...]:
    """Extra keyword arguments for ``can.Bus`` (e.g. socketcand's ``host`` and ``port``)."""
    options = tuple((key, r.scalar(key)) for key in r.names())
    r.finish()
    return options


def _joint(
    r: TableReader, legs: tuple[LegDescription, ...], buses: tuple[BusDescription, ...]
) -> JointDescription:
    leg_names = [leg.name for leg in legs]
    bus_by_name = {b.name: b for b in buses}
    name = r.string("name")
    leg = r.string("leg", choices=leg_names)
    role = r.string("role", choices=ROLES)
    bus_name = r.string("bus", choices=list(bus_by_name))
    bus = bus_by_name[bus_name]
    id_lo, id_hi = _ID_RANGE[bus.type]
    device_id = r.integer("id", lo=id_lo, hi=id_hi)
    lower = r.number("lower", lo=-4 * math.pi, hi=4 * math.pi)
    upper = r.number("upper", lo=-4 * math.pi, hi=4 * math.pi)
    if lower >= upper:
        raise r.error("upper", f"must be greater than lower ({lower})")
    neutral = r.number("neutral", lo=lower, hi=upper)
    direction = r.number("direction", 1.0)
    if direction not in (-1.0, 1.0):
        raise r.error("direction", f"{toml_value(direction)} is not one of: 1, -1")
    sign = r.integer("sign", 1, lo=-1, hi=1)
    if sign == 0:
        raise r.error("sign", "0 is not one of: 1, -1")
    joint = JointDescription(
        name=name,
        leg=leg,
        role=role,  # type: ignore[arg-type]
        bus=bus_name,
        device_id=device_id,
        neutral=neutral,
        direction=direction,
        scale=r.number("scale", 1.0, lo=0.0, hi=10.0),
        lower=lower,
        upper=upper,
        max_speed=r.number("max_speed", lo=0.01, hi=100.0),
        rest=r.number("rest", neutral, lo=lower, hi=upper),
        sign=sign,
    )
    if bus.type == "lx224":
        joint = replace(joint, center_units=r.integer("center_units", 500, lo=0, hi=1000))
    else:
        model = r.string("motor_model", "AK80-9", choices=tuple(MODELS))
        limits = motor_limits(model)
        joint = replace(
            joint,
            motor_model=model,
            kp=r.number("kp", lo=0.0, hi=limits.kp_max),
            kd=r.number("kd", lo=0.0, hi=limits.kd_max),
            zero_offset=r.number("zero_offset", 0.0, lo=-4 * math.pi, hi=4 * math.pi),
            reply_length=r.integer("reply_length", 8, lo=6, hi=8),
        )
        if joint.reply_length == 7:
            raise r.error("reply_length", "7 is not one of: 6, 8")
    r.finish()
    return joint


def _imu(r: TableReader) -> ImuDescription:
    imu = ImuDescription(
        protocol=r.string("protocol", choices=("witmotion", "bno08x-rvc")),  # type: ignore[arg-type]
        port=r.string("port"),
        baud=r.integer("baud", 115200, lo=1200, hi=3_000_000),
        mounting=tuple(r.numbers("mounting", 3, [0.0, 0.0, 0.0])),  # type: ignore[arg-type]
        stale_after=r.number("stale_after", 0.1, lo=0.001, hi=10.0),
    )
    r.finish()
    return imu


def _feedback(r: TableReader) -> FeedbackDescription:
    gains = FeedbackDescription(
        kp=r.number("kp", lo=-100.0, hi=100.0),
        kr=r.number("kr", lo=-100.0, hi=100.0),
        ky=r.number("ky", lo=-100.0, hi=100.0),
    )
    r.finish()
    return gains


def _faults(r: TableReader, rate_hz: float) -> FaultPolicy:
    if r.has("silent_ticks_to_estop"):
        ticks = r.raw_value("silent_ticks_to_estop")
        hint = (
            f"; {ticks} ticks at {rate_hz:g} Hz is silent_seconds_to_estop = {ticks / rate_hz:g}"
            if isinstance(ticks, int | float) and not isinstance(ticks, bool)
            else ""
        )
        raise r.error(
            "silent_ticks_to_estop",
            f"replaced by silent_seconds_to_estop (seconds, the same for every bus type){hint}",
        )
    policy = FaultPolicy(
        silent_seconds_to_estop=r.number("silent_seconds_to_estop", 0.1, lo=0.001, hi=60.0),
        estop_action=r.string("estop_action", "hold", choices=("hold", "unload")),  # type: ignore[arg-type]
        overrun_burst=r.integer("overrun_burst", 5, lo=1, hi=10_000),
    )
    r.finish()
    return policy


def _realtime(r: TableReader) -> RealtimeDescription:
    priority = r.integer("priority", 0, lo=0, hi=99)
    rt = RealtimeDescription(
        priority=priority or None,
        lock_memory=r.boolean("lock_memory", True),
        freeze_gc=r.boolean("freeze_gc", True),
    )
    r.finish()
    return rt


def _zenoh(root: TableReader, robot_id: str, file: str) -> dict[str, Any]:
    """The ``[zenoh]`` table, validated by the link that will use it."""
    table = dict(root.raw("zenoh", {}))
    try:
        LinkConfig.from_description(table, robot_id, source=Path(file))
    except LinkConfigError as err:
        raise ConfigError(file, "zenoh", str(err)) from err
    return table


def _recording(r: TableReader) -> RecordingDescription:
    rec = RecordingDescription(
        enabled=r.boolean("enabled", True),
        directory=r.string("directory", "/var/lib/gaitd/recordings"),
        rotate_megabytes=r.number("rotate_megabytes", 256.0, lo=1.0, hi=1e6),
        rotate_minutes=r.number("rotate_minutes", 30.0, lo=0.1, hi=1e5),
    )
    r.finish()
    return rec
