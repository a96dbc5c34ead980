"""One simulated LX-224HV servo: what it does with each command of the protocol table.

State per servo (docs/ref/lx224hv.md §2): ID, position with move-time interpolation and the speed
limit (0.18 s per 60°), wait-move/start/stop, load/unload (a move loads the servo, as the
LX firmware does: PyLX-16A's swapped torque calls went unnoticed for years because moves
still worked, docs/ref/lx224hv.md §4), angle offset (RAM adjust, EEPROM commit), angle/voltage/
temperature limits, motor mode, LED and LED-error mask, supply voltage and temperature.
Over-temperature or a supply outside the voltage limits unloads the servo and sets its
error bits (bit0 temperature, bit1 voltage).

Positions are kept in *shaft* units (where the horn physically is, 0–1000 = 0–240°);
the servo reports and accepts *logical* units = shaft − offset. Saved values live in an
:class:`Eeprom` record the bus persists. After an EEPROM write the servo is busy for
``FLASH_BUSY_S`` and ignores the bus, which is why bring-up waits before reading back.

Pure: time is passed in (seconds on the bus's clock); no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields

from drivers.lx224.protocol import (
    CENTER_UNITS,
    MAX_SPEED_UNITS_S,
    UNIT_RAD,
    LxCommand,
    Message,
)

FLASH_BUSY_S = 0.03


@dataclass
class Eeprom:
    """The values an LX-224HV keeps across power-down, with factory defaults (§2, §3)."""

    servo_id: int = 1
    offset: int = 0
    angle_min: int = 0
    angle_max: int = 1000
    vin_min_mv: int = 4500
    vin_max_mv: int = 14000
    temp_max_c: int = 85
    led_off: int = 0
    led_error_mask: int = 7

    def to_dict(self) -> dict[str, int]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Eeprom:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown EEPROM fields {sorted(unknown)}; known: {sorted(known)}")
        values: dict[str, int] = {}
        for name, value in data.items():
            if not isinstance(value, int):
                raise ValueError(f"EEPROM field {name} = {value!r} is not an integer")
            values[name] = value
        return cls(**values)


@dataclass
class ServoFaults:
    """Injected faults of one servo (see ``sim_stub.lx224_faults``)."""

    absent: bool = False
    silent: bool = False
    drop_probability: float = 0.0
    delay_s: float = 0.0
    bad_checksum_probability: float = 0.0


@dataclass(frozen=True)
class _Motion:
    """Shaft position ``p0 + velocity·(t − t0)`` until ``t_end``, then exactly ``p1``."""

    t0: float
    p0: float
    velocity: float = 0.0
    t_end: float = -math.inf
    p1: float = math.nan

    def at(self, t: float) -> float:
        if t >= self.t_end:
            return self.p0 if math.isnan(self.p1) else self.p1
        return self.p0 + self.velocity * (t - self.t0)


class SimServo:
    """The state and command semantics of one LX-224HV on a simulated bus."""

    def __init__(
        self,
        eeprom: Eeprom,
        clock: Callable[[], float],
        *,
        position_units: float = CENTER_UNITS,
        vin_mv: int = 11100,
        temperature_c: int = 35,
    ) -> None:
        self.eeprom = eeprom
        self.vin_mv = vin_mv
        self.temperature_c = temperature_c
        self.faults = ServoFaults()
        self.loaded = False
        self.motor_mode = 0
        self.motor_speed = 0
        self.error_bits = 0
        self.offset = eeprom.offset
        self.last_move = (int(position_units), 0)
        self.busy_until = -math.inf
        self._clock = clock
        self._wait_move: tuple[int, int] | None = None
        self._motion = _Motion(clock(), float(position_units) + eeprom.offset)
        self.felt_shaft_units: float | None = None
        """Where a plant with physics has the shaft [position units], load included: what
        POS_READ then reports (the servo's potentiometer), while the servo's own motion
        (:attr:`shaft_units`) stays the target its position loop drives to."""

    @property
    def servo_id(self) -> int:
        return self.eeprom.servo_id

    @property
    def shaft_units(self) -> float:
        """Where the servo's own motion has the shaft now, in position units (the target
        for a plant with physics; the shaft itself for one without)."""
        return self._motion.at(self._clock())

    @property
    def position_units(self) -> float:
        """The servo's own motion as it reports positions (shaft − offset), unrounded."""
        return self.shaft_units - self.offset

    @property
    def angle_rad(self) -> float:
        """Shaft angle from the servo's centre (500 units) in radians, servo frame."""
        return (self.shaft_units - CENTER_UNITS) * UNIT_RAD

    def hears(self, servo_id: int, t: float) -> bool:
        """Whether this servo acts on a frame addressed to ``servo_id`` ending at ``t``."""
        if self.faults.absent or t < self.busy_until:
            return False
        return servo_id in (self.eeprom.servo_id, 0xFE)

    def execute(self, msg: Message, t: float) -> tuple[tuple[int, ...] | None, bool]:
        """Act on ``msg`` at time ``t`` [s]. Returns (reply values or None, EEPROM changed)."""
        self._protect(t)
        handler = _WRITES.get(msg.command)
        if handler is not None:
            saved = handler(self, msg.values, t)
            if saved:
                self.busy_until = t + FLASH_BUSY_S
            return None, saved
        return self._read(msg.command, t), False

    def _protect(self, t: float) -> None:
        e = self.eeprom
        bits = (1 if self.temperature_c > e.temp_max_c else 0) | (
            0 if e.vin_min_mv <= self.vin_mv <= e.vin_max_mv else 2
        )
        if bits and self.loaded:
            self._hold(t)
            self.loaded = False
        self.error_bits = bits

    def _hold(self, t: float) -> None:
        self._motion = _Motion(t, self._motion.at(t))

    def _move(self, position: int, time_ms: int, t: float) -> None:
        if self.error_bits:
            return
        e = self.eeprom
        target = min(max(position, e.angle_min), e.angle_max) + self.offset
        start = self._motion.at(t)
        duration = max(time_ms / 1000.0, abs(target - start) / MAX_SPEED_UNITS_S)
        velocity = (target - start) / duration if duration > 0 else 0.0
        self._motion = _Motion(t, start, velocity, t + duration, target)
        self.last_move = (position, time_ms)
        self.loaded = True
        self.motor_mode = 0

    def _read(self, command: LxCommand, t: float) -> tuple[int, ...]:
        if command is LxCommand.POS_READ:
            shaft = self._motion.at(t) if self.felt_shaft_units is None else self.felt_shaft_units
            return (max(-32768, min(32767, round(shaft - self.offset))),)
        return _READS[command](self)


_READS: dict[LxCommand, Callable[[SimServo], tuple[int, ...]]] = {
    LxCommand.MOVE_TIME_READ: lambda s: s.last_move,
    LxCommand.MOVE_TIME_WAIT_READ: lambda s: s._wait_move or (0, 0),
    LxCommand.ID_READ: lambda s: (s.eeprom.servo_id,),
    LxCommand.ANGLE_OFFSET_READ: lambda s: (s.offset,),
    LxCommand.ANGLE_LIMIT_READ: lambda s: (s.eeprom.angle_min, s.eeprom.angle_max),
    LxCommand.VIN_LIMIT_READ: lambda s: (s.eeprom.vin_min_mv, s.eeprom.vin_max_mv),
    LxCommand.TEMP_MAX_LIMIT_READ: lambda s: (s.eeprom.temp_max_c,),
    LxCommand.TEMP_READ: lambda s: (max(0, min(255, s.temperature_c)),),
    LxCommand.VIN_READ: lambda s: (max(0, min(65535, s.vin_mv)),),
    LxCommand.OR_MOTOR_MODE_READ: lambda s: (s.motor_mode, 0, s.motor_speed),
    LxCommand.LOAD_OR_UNLOAD_READ: lambda s: (int(s.loaded),),
    LxCommand.LED_CTRL_READ: lambda s: (s.eeprom.led_off,),
    LxCommand.LED_ERROR_READ: lambda s: (s.eeprom.led_error_mask,),
}


def _move_time_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s._move(v[0], v[1], t)
    return False


def _move_time_wait_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s._wait_move = (v[0], v[1])
    return False


def _move_start(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    if s._wait_move is not None:
        s._move(*s._wait_move, t)
        s._wait_move = None
    return False


def _move_stop(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    if s.motor_mode == 0:  # MOVE_STOP does nothing in motor mode (docs/ref/lx224hv.md §2 errata)
        s._hold(t)
    return False


def _id_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.servo_id = v[0]
    return True


def _offset_adjust(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    here = s._motion.at(t)
    shift = v[0] - s.offset
    s.offset = v[0]
    if s.loaded and s.motor_mode == 0 and shift:
        # The servo holds its logical position, so the shaft moves by the change at once.
        duration = abs(shift) / MAX_SPEED_UNITS_S
        s._motion = _Motion(t, here, shift / duration, t + duration, here + shift)
    return False


def _offset_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.offset = s.offset
    return True


def _angle_limit_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.angle_min, s.eeprom.angle_max = v
    return True


def _vin_limit_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.vin_min_mv, s.eeprom.vin_max_mv = v
    return True


def _temp_limit_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.temp_max_c = v[0]
    return True


def _motor_mode_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.motor_mode, _, s.motor_speed = v
    here = s._motion.at(t)
    if s.motor_mode == 1 and not s.error_bits:
        velocity = s.motor_speed / 1000.0 * MAX_SPEED_UNITS_S
        s._motion = _Motion(t, here, velocity, math.inf)
        s.loaded = True
    else:
        s._hold(t)
    return False


def _load_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    if v[0] == 0 or not s.error_bits:
        s._hold(t)
        s.loaded = bool(v[0])
    return False


def _led_ctrl_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.led_off = v[0]
    return True


def _led_error_write(s: SimServo, v: tuple[int, ...], t: float) -> bool:
    s.eeprom.led_error_mask = v[0]
    return True


_WRITES: dict[LxCommand, Callable[[SimServo, tuple[int, ...], float], bool]] = {
    LxCommand.MOVE_TIME_WRITE: _move_time_write,
    LxCommand.MOVE_TIME_WAIT_WRITE: _move_time_wait_write,
    LxCommand.MOVE_START: _move_start,
    LxCommand.MOVE_STOP: _move_stop,
    LxCommand.ID_WRITE: _id_write,
    LxCommand.ANGLE_OFFSET_ADJUST: _offset_adjust,
    LxCommand.ANGLE_OFFSET_WRITE: _offset_write,
    LxCommand.ANGLE_LIMIT_WRITE: _angle_limit_write,
    LxCommand.VIN_LIMIT_WRITE: _vin_limit_write,
    LxCommand.TEMP_MAX_LIMIT_WRITE: _temp_limit_write,
    LxCommand.OR_MOTOR_MODE_WRITE: _motor_mode_write,
    LxCommand.LOAD_OR_UNLOAD_WRITE: _load_write,
    LxCommand.LED_CTRL_WRITE: _led_ctrl_write,
    LxCommand.LED_ERROR_WRITE: _led_error_write,
}
