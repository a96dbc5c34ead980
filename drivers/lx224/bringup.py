"""Bring-up of LX-224HV servos: scan, inspect, and the writes that change saved settings.

The only place that writes servo EEPROM (ID, angle offset, angle/voltage/temperature
limits; docs/ref/lx224hv.md §2 "Saved" and §3 "Flash/EEPROM caveats"). Every saved write is followed
by ``settle`` seconds (the servo ignores the bus while its flash is written; [LSS] waits
50 ms) and verified by reading it back, because writes are never acknowledged. ID writes
are never broadcast, and refuse to create a duplicate. Used by the ``gaitd servo`` tools
and calibration, never by the control loop.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass

from drivers.errors import DeviceInitError, DeviceTimeoutError
from drivers.lx224.link import LX224Link
from drivers.lx224.protocol import LxCommand, encode_request
from drivers.lx224.wire import BROADCAST_ID, MAX_SERVO_ID

EEPROM_SETTLE_S = 0.05


@dataclass(frozen=True)
class ScanEntry:
    """One ID that answered a scan: ``garbled`` means two servos answered at once."""

    servo_id: int
    garbled: bool
    position: int | None = None
    vin_mv: int | None = None
    temperature_c: int | None = None


@dataclass(frozen=True)
class ServoInfo:
    """Everything a servo reports (units: position units, mV, °C, offset units)."""

    servo_id: int
    position: int
    vin_mv: int
    temperature_c: int
    loaded: bool
    motor_mode: bool
    motor_speed: int
    offset: int
    angle_min: int
    angle_max: int
    vin_min_mv: int
    vin_max_mv: int
    temp_max_c: int
    led_on: bool
    led_error_mask: int


def scan(link: LX224Link, ids: Iterable[int] = range(MAX_SERVO_ID + 1)) -> list[ScanEntry]:
    """Which of ``ids`` answer a POS_READ, with their position, supply and temperature."""
    found = []
    for servo_id in ids:
        answer = link.transact(servo_id, LxCommand.POS_READ)
        if answer.values is None:
            if answer.garbled:
                found.append(ScanEntry(servo_id, garbled=True))
            continue
        vin = link.transact(servo_id, LxCommand.VIN_READ).values
        temp = link.transact(servo_id, LxCommand.TEMP_READ).values
        found.append(
            ScanEntry(
                servo_id,
                garbled=answer.garbled,
                position=answer.values[0],
                vin_mv=vin[0] if vin else None,
                temperature_c=temp[0] if temp else None,
            )
        )
    return found


def read_info(link: LX224Link, servo_id: int) -> ServoInfo:
    """Read every value of one servo; DeviceTimeoutError / DeviceInitError (garbled)."""
    _check_id(servo_id)
    mode, _, speed = link.ask(servo_id, LxCommand.OR_MOTOR_MODE_READ)
    angle_min, angle_max = link.ask(servo_id, LxCommand.ANGLE_LIMIT_READ)
    vin_min, vin_max = link.ask(servo_id, LxCommand.VIN_LIMIT_READ)
    return ServoInfo(
        servo_id=servo_id,
        position=link.ask(servo_id, LxCommand.POS_READ)[0],
        vin_mv=link.ask(servo_id, LxCommand.VIN_READ)[0],
        temperature_c=link.ask(servo_id, LxCommand.TEMP_READ)[0],
        loaded=bool(link.ask(servo_id, LxCommand.LOAD_OR_UNLOAD_READ)[0]),
        motor_mode=bool(mode),
        motor_speed=speed,
        offset=link.ask(servo_id, LxCommand.ANGLE_OFFSET_READ)[0],
        angle_min=angle_min,
        angle_max=angle_max,
        vin_min_mv=vin_min,
        vin_max_mv=vin_max,
        temp_max_c=link.ask(servo_id, LxCommand.TEMP_MAX_LIMIT_READ)[0],
        led_on=link.ask(servo_id, LxCommand.LED_CTRL_READ)[0] == 0,
        led_error_mask=link.ask(servo_id, LxCommand.LED_ERROR_READ)[0],
    )


def find_single(link: LX224Link) -> int:
    """The ID of the one servo on the bus (broadcast ID_READ, which every servo answers).

    DeviceTimeoutError if none answers, DeviceInitError if several do."""
    answer = link.transact(BROADCAST_ID, LxCommand.ID_READ)
    if answer.values is None:
        if answer.garbled:
            raise DeviceInitError(
                f"several servos answered on {link.url}: connect only the servo to renumber"
            )
        raise DeviceTimeoutError(f"no servo answered an ID read on {link.url}")
    return answer.values[0]


def set_id(
    link: LX224Link, new_id: int, old_id: int | None = None, settle: float = EEPROM_SETTLE_S
) -> int:
    """Give the servo ``old_id`` (default: the only servo on the bus) the ID ``new_id``.

    Refuses when ``new_id`` already answers (that would make a duplicate). Verifies by
    reading the ID back under the new number and checking the old one is gone. Returns
    the old ID."""
    _check_id(new_id)
    old = find_single(link) if old_id is None else old_id
    _check_id(old)
    if link.ask(old, LxCommand.ID_READ)[0] != old:
        raise DeviceInitError(f"servo {old} reports another ID; is the bus shared?")
    if new_id == old:
        return old
    taken = link.transact(new_id, LxCommand.ID_READ)
    if taken.values is not None or taken.garbled:
        raise DeviceInitError(f"ID {new_id} is already used on {link.url}; nothing written")
    link.send(old, LxCommand.ID_WRITE, new_id)
    time.sleep(settle)
    try:
        confirmed = link.ask(new_id, LxCommand.ID_READ)[0]
    except DeviceTimeoutError as err:
        raise DeviceInitError(f"servo {old} did not take ID {new_id}: {err}") from err
    if confirmed != new_id or link.transact(old, LxCommand.ID_READ).values is not None:
        raise DeviceInitError(f"ID change {old} → {new_id} not confirmed by read-back")
    return old


def move(link: LX224Link, servo_id: int, position: int, time_ms: int) -> None:
    """Move one servo to ``position`` (0–1000) in ``time_ms``; it must answer first."""
    encode_request(servo_id, LxCommand.MOVE_TIME_WRITE, position, time_ms)
    link.ask(servo_id, LxCommand.POS_READ)
    link.send(servo_id, LxCommand.MOVE_TIME_WRITE, position, time_ms)


def set_load(link: LX224Link, servo_id: int, loaded: bool) -> None:
    """Torque on or off, verified by LOAD_OR_UNLOAD_READ."""
    link.ask(servo_id, LxCommand.LOAD_OR_UNLOAD_READ)
    link.send(servo_id, LxCommand.LOAD_OR_UNLOAD_WRITE, int(loaded))
    _verify(link, servo_id, LxCommand.LOAD_OR_UNLOAD_READ, (int(loaded),))


def adjust_offset(link: LX224Link, servo_id: int, offset: int) -> None:
    """Set the angle offset (−125…125 units) in RAM; the servo moves at once. Not saved."""
    encode_request(servo_id, LxCommand.ANGLE_OFFSET_ADJUST, offset)
    link.ask(servo_id, LxCommand.ANGLE_OFFSET_READ)
    link.send(servo_id, LxCommand.ANGLE_OFFSET_ADJUST, offset)
    _verify(link, servo_id, LxCommand.ANGLE_OFFSET_READ, (offset,))


def commit_offset(link: LX224Link, servo_id: int, settle: float = EEPROM_SETTLE_S) -> int:
    """Save the current adjusted offset to EEPROM; returns it."""
    offset = link.ask(servo_id, LxCommand.ANGLE_OFFSET_READ)
    link.send(servo_id, LxCommand.ANGLE_OFFSET_WRITE)
    time.sleep(settle)
    _verify(link, servo_id, LxCommand.ANGLE_OFFSET_READ, offset)
    return offset[0]


def write_angle_limits(
    link: LX224Link, servo_id: int, low: int, high: int, settle: float = EEPROM_SETTLE_S
) -> None:
    """Save the angle limits (position units, ``low`` < ``high``)."""
    _saved_write(
        link,
        servo_id,
        LxCommand.ANGLE_LIMIT_WRITE,
        LxCommand.ANGLE_LIMIT_READ,
        (low, high),
        settle=settle,
    )


def write_vin_limits(
    link: LX224Link, servo_id: int, low_mv: int, high_mv: int, settle: float = EEPROM_SETTLE_S
) -> None:
    """Save the supply-voltage limits [mV]; read the factory ones first (docs/ref/lx224hv.md §2)."""
    _saved_write(
        link,
        servo_id,
        LxCommand.VIN_LIMIT_WRITE,
        LxCommand.VIN_LIMIT_READ,
        (low_mv, high_mv),
        settle=settle,
    )


def write_temp_limit(
    link: LX224Link, servo_id: int, max_c: int, settle: float = EEPROM_SETTLE_S
) -> None:
    """Save the over-temperature limit (50–100 °C)."""
    _saved_write(
        link,
        servo_id,
        LxCommand.TEMP_MAX_LIMIT_WRITE,
        LxCommand.TEMP_MAX_LIMIT_READ,
        (max_c,),
        settle=settle,
    )


def _saved_write(
    link: LX224Link,
    servo_id: int,
    write: LxCommand,
    read: LxCommand,
    values: tuple[int, ...],
    *,
    settle: float,
) -> None:
    encode_request(servo_id, write, *values)  # ValueError before anything is sent
    link.ask(servo_id, read)  # present, and not a duplicate, before anything is written
    link.send(servo_id, write, *values)
    time.sleep(settle)
    _verify(link, servo_id, read, values)


def _verify(link: LX224Link, servo_id: int, read: LxCommand, expected: tuple[int, ...]) -> None:
    got = link.ask(servo_id, read)
    if got != expected:
        raise DeviceInitError(f"servo {servo_id}: {read.name} reads {got}, expected {expected}")


def _check_id(servo_id: int) -> None:
    if not 0 <= servo_id <= MAX_SERVO_ID:
        raise ValueError(f"servo ID {servo_id} outside 0..{MAX_SERVO_ID}")
