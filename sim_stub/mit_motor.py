"""Simulated MIT-protocol motors on a python-can bus: the device side of ``drivers.mit_can``.

Each :class:`SimMotor` behaves like Katz's firmware / CubeMars MIT mode (docs/ref/mit-can.md §1):

- one reply per accepted frame (standard ID = its CAN_ID, 8 bytes), sent with ID
  CAN_MASTER and packed *before* the frame is applied; 6 or 8 bytes (temperature, error);
- MENU / MOTOR MODE state machine: 0xFC enters, 0xFD exits from any state, 0xFE zeroes only
  in MENU (ignored in motor mode); commands are stored in any state, applied only in motor
  mode, so a stale command is replayed on entering it (the "initial kick");
- after 0xFE the motor is deaf for ``zero_time`` seconds, then reads 0 where it stood;
- the CAN timeout watchdog: in motor mode, no frame for ``can_timeout`` s (0 = off) zeroes
  the command;
- joint dynamics ``I·dv/dt = τ − b·v`` with ``τ = kp(p_des − p) + kd(v_des − v) + τ_ff``
  clamped to ±T_MAX; positions beyond ±P_MAX wrap in the replies as the firmware's do.

Faults: :meth:`SimMitMotors.inject` (silent motor, error code, reply delay, temperature)
and :meth:`SimMitMotors.inject_bus_error` (error frames; bus-off also silences the bus
until "restarted"). :class:`SimHostAdapter` is the host's side: an adapter whose sends fail
with ENOBUFS and which can go down, as socketcan does.

Two ways to run: call :meth:`SimMitMotors.step` from your own loop (deterministic tests, a
plant), or :meth:`SimMitMotors.start` a serving thread on the monotonic clock and
:meth:`SimMitMotors.close` it. A plant that owns the dynamics (the physics twin: the motor
*is* its joint) builds the motors with ``dynamics=False``, reads each motor's
:attr:`SimMotor.applied` command and sets ``position`` / ``velocity`` under ``sim.lock``.

Not modelled: wire time and arbitration (the virtual bus delivers at once), gravity and
load, friction other than viscous, the current loop, heating (temperature is a number you
set), the single-turn encoder ambiguity after a power cycle, servo mode.
"""

from __future__ import annotations

import bisect
import errno
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal

import can

from drivers.mit_can.codec import (
    COMMAND_LENGTH,
    MitCommand,
    Special,
    pack_reply,
    parse_special,
    unpack_command,
)
from drivers.mit_can.health import (
    CAN_ERR_ACK,
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_RESTARTED,
)
from drivers.mit_can.models import MotorLimits, limits_for

_SUBSTEP = 0.0005  # [s] integration step of the joint dynamics
_MAX_GAP = 1.0  # [s] longer gaps between two steps are integrated as this long
_POLL = 0.01  # [s] the longest the serving thread sleeps without traffic: it wakes for
# frames and due replies; the joints are integrated up to each wake-up, whenever it comes
_IDLE = MitCommand(position=0.0, velocity=0.0, kp=0.0, kd=0.0, torque=0.0)

BusError = Literal["bus_off", "restarted", "error_passive", "error_active", "ack"]
_ERROR_FRAMES: dict[str, tuple[int, int]] = {  # kind → (class bits, data[1])
    "bus_off": (CAN_ERR_BUSOFF, 0),
    "restarted": (CAN_ERR_RESTARTED, 0),
    "error_passive": (CAN_ERR_CRTL, 0x30),
    "error_active": (CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE),
    "ack": (CAN_ERR_ACK, 0),
}


@dataclass(frozen=True)
class SimMotorSpec:
    """One simulated motor. ``inertia`` [kg·m²] and ``damping`` [N·m·s/rad] at the output,
    initial ``position`` [rad] from the encoder zero, ``can_timeout`` [s] (0 = watchdog off),
    ``zero_time`` [s] deaf after 0xFE (real motors ~1 s), ``temperature`` [°C]."""

    can_id: int
    model: str = "AK80-9"
    inertia: float = 0.02
    damping: float = 0.05
    reply_length: int = 8
    position: float = 0.0
    can_timeout: float = 0.0
    zero_time: float = 0.05
    temperature: int = 30
    limits: MotorLimits | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.can_id <= 127:
            raise ValueError(f"sim motor CAN ID must be 0–127, got {self.can_id}")
        if self.reply_length not in (6, 8):
            raise ValueError(f"sim motor {self.can_id}: reply_length must be 6 or 8")
        if not (self.inertia > 0 and self.damping >= 0):
            raise ValueError(f"sim motor {self.can_id}: inertia must be > 0, damping >= 0")


class SimMotor:
    """The firmware state of one motor; attributes are what a plant reads and sets."""

    def __init__(self, spec: SimMotorSpec) -> None:
        self.spec = spec
        self.limits = spec.limits if spec.limits is not None else limits_for(spec.model)
        self.position = spec.position  # [rad] from the encoder zero
        self.velocity = 0.0  # [rad/s]
        self.in_motor_mode = False
        self.command = _IDLE  # the stored command, motor units
        self.watchdog_tripped = False
        self.temperature = spec.temperature
        self.error_code = 0
        self.silent = False
        self.delay = 0.0  # [s] added before each reply
        self.frames_accepted = 0
        self.last_frame: float | None = None
        self.deaf_until = -math.inf

    @property
    def applied(self) -> MitCommand:
        """The command the firmware's control law runs on now: the stored one in motor
        mode, all zeros (no torque) outside it."""
        return self.command if self.in_motor_mode else _IDLE

    def torque(self) -> float:
        """Output torque [N·m] the firmware applies now (zero outside motor mode)."""
        c = self.applied
        tau = c.kp * (c.position - self.position) + c.kd * (c.velocity - self.velocity) + c.torque
        return min(max(tau, -self.limits.t_max), self.limits.t_max)

    def advance(self, dt: float) -> None:
        """Integrate the joint dynamics over ``dt`` [s] (semi-implicit Euler substeps)."""
        if dt <= 0:
            return
        dt = min(dt, _MAX_GAP)
        steps = math.ceil(dt / _SUBSTEP)
        h = dt / steps
        inertia, damping = self.spec.inertia, self.spec.damping
        # torque() inlined, constants hoisted: this loop runs for every motor at 2 kHz in a
        # kinematic world, and is most of that world's CPU
        c, t_max, gain = self.applied, self.limits.t_max, h / inertia
        kp, kd, p_des, v_des, t_ff = c.kp, c.kd, c.position, c.velocity, c.torque
        p, v = self.position, self.velocity
        for _ in range(steps):
            tau = kp * (p_des - p) + kd * (v_des - v) + t_ff
            if tau > t_max:
                tau = t_max
            elif tau < -t_max:
                tau = -t_max
            v += gain * (tau - damping * v)
            p += h * v
        self.position, self.velocity = p, v

    def check_watchdog(self, now: float) -> None:
        timeout = self.spec.can_timeout
        last = self.last_frame
        if timeout > 0 and self.in_motor_mode and last is not None and now - last > timeout:
            self.command = _IDLE
            self.watchdog_tripped = True

    def handle(self, data: bytes, now: float) -> bytes | None:
        """Take one 8-byte frame addressed to this motor; the reply, or ``None`` if deaf."""
        if self.silent or now < self.deaf_until:
            return None
        reply = self._reply()  # packed before the frame is applied, as the firmware does
        self.frames_accepted += 1
        self.last_frame = now
        self.watchdog_tripped = False
        special = parse_special(data)
        if special is Special.ENTER_MOTOR_MODE:
            self.in_motor_mode = True
        elif special is Special.EXIT_MOTOR_MODE:
            self.in_motor_mode = False
        elif special is Special.SET_ZERO:
            if not self.in_motor_mode:
                self.position = 0.0
                self.deaf_until = now + self.spec.zero_time
        else:
            self.command = unpack_command(self.limits, data)
        return reply

    def _reply(self) -> bytes:
        if self.spec.reply_length == 6:
            return pack_reply(
                self.limits, self.spec.can_id, self.position, self.velocity, self.torque()
            )
        return pack_reply(
            self.limits,
            self.spec.can_id,
            self.position,
            self.velocity,
            self.torque(),
            temperature=self.temperature,
            error_code=self.error_code,
        )


class SimMitMotors:
    """The motors of one bus. ``bus`` is the sim's own python-can bus (the caller owns it);
    ``master_id`` is the CAN_MASTER the replies go to. ``dynamics``: integrate each motor's
    joint as a free inertia; ``False`` when a plant moves the joints (module docstring)."""

    def __init__(self, bus: can.BusABC, motors: Sequence[SimMotorSpec], master_id: int = 0,
                 *, dynamics: bool = True) -> None:
        ids = [m.can_id for m in motors]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate sim motor CAN IDs {sorted(ids)}")
        self.lock = threading.RLock()
        self._bus = bus
        self._master_id = master_id
        self._motors = {m.can_id: SimMotor(m) for m in motors}
        self._dynamics = dynamics
        self._pending: list[tuple[float, int, bytes]] = []  # (due, seq, reply) by due
        self._seq = 0
        self._t: float | None = None
        self._bus_off = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def motor(self, can_id: int) -> SimMotor:
        try:
            return self._motors[can_id]
        except KeyError:
            raise ValueError(
                f"no sim motor with CAN ID {can_id}; have {sorted(self._motors)}"
            ) from None

    @property
    def next_due(self) -> float:
        """When the next delayed reply is due [s, the serving clock]; inf if none."""
        with self.lock:
            return self._pending[0][0] if self._pending else math.inf

    # --- running ---------------------------------------------------------------------

    def step(self, now: float) -> None:
        """Advance the dynamics to ``now`` [s], then serve the frames that have arrived.

        Not while the serving thread runs: it owns the bus and the clock then.
        """
        if self._thread is not None:
            raise RuntimeError("step() while the serving thread runs; close() it first")
        with self.lock:
            self.advance(now)
            self.serve(now)

    def advance(self, now: float) -> None:
        """Integrate every motor's dynamics up to ``now`` [s] (with ``dynamics``; the
        watchdogs run either way)."""
        with self.lock:
            dt = 0.0 if self._t is None else now - self._t
            self._t = now
            for m in self._motors.values():
                m.check_watchdog(now)
                if self._dynamics:
                    m.advance(dt)

    def serve(self, now: float) -> None:
        """Answer every frame waiting on the bus and send the replies that are due."""
        with self.lock:
            while (msg := self._bus.recv(timeout=0)) is not None:
                self._handle(msg, now)
            self._send_due(now)

    def start(self) -> None:
        """Serve from a background thread on ``time.monotonic()`` until :meth:`close`."""
        if self._thread is not None:
            raise RuntimeError("the sim is already serving")
        self._stop.clear()
        with self.lock:
            self._t = None  # the thread's clock is time.monotonic(), whatever step() used
        self._thread = threading.Thread(target=self._run, name="sim-mit-motors", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the serving thread (if any); the bus stays open, its owner shuts it down."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None

    def __enter__(self) -> SimMitMotors:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- faults ----------------------------------------------------------------------

    def inject(
        self,
        can_id: int,
        *,
        silent: bool | None = None,
        error_code: int | None = None,
        delay: float | None = None,
        temperature: int | None = None,
    ) -> None:
        """Change a motor's faults: ``silent`` (no reply, commands ignored), ``error_code``
        (0–255, reported in 8-byte replies only), ``delay`` [s] before each reply,
        ``temperature`` [°C]. ``None`` leaves a setting as it is."""
        m = self.motor(can_id)
        if error_code is not None and (m.spec.reply_length != 8 or not 0 <= error_code <= 255):
            raise ValueError(f"motor {can_id}: error codes are 0–255 and need 8-byte replies")
        if delay is not None and not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"motor {can_id}: delay must be >= 0 s, got {delay!r}")
        if temperature is not None and not 0 <= temperature <= 255:
            raise ValueError(f"motor {can_id}: temperature must be 0–255 °C")
        with self.lock:
            if silent is not None:
                m.silent = silent
            if error_code is not None:
                m.error_code = error_code
            if delay is not None:
                m.delay = delay
            if temperature is not None:
                m.temperature = temperature

    def inject_bus_error(self, kind: BusError) -> None:
        """Put an error frame of ``kind`` on the bus. ``bus_off`` also stops all traffic
        to and from the motors until ``restarted``."""
        if kind not in _ERROR_FRAMES:
            raise ValueError(f"unknown bus error {kind!r}; allowed: {', '.join(_ERROR_FRAMES)}")
        classes, state = _ERROR_FRAMES[kind]
        with self.lock:
            self._bus_off = {"bus_off": True, "restarted": False}.get(kind, self._bus_off)
            self._bus.send(
                can.Message(
                    arbitration_id=classes,
                    is_error_frame=True,
                    data=bytes((0, state, 0, 0, 0, 0, 0, 0)),
                    is_extended_id=False,
                ),
                timeout=0,
            )

    # --- internals -------------------------------------------------------------------

    def _handle(self, msg: can.Message, now: float) -> None:
        if self._bus_off or msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
            return
        m = self._motors.get(msg.arbitration_id)
        if m is None or msg.dlc != COMMAND_LENGTH:
            return
        reply = m.handle(bytes(msg.data), now)
        if reply is None:
            return
        self._seq += 1
        bisect.insort(self._pending, (now + m.delay, self._seq, reply))

    def _send_due(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            _, _, reply = self._pending.pop(0)
            if not self._bus_off:
                self._bus.send(
                    can.Message(arbitration_id=self._master_id, data=reply, is_extended_id=False),
                    timeout=0,
                )

    def _run(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                due = self._pending[0][0] - time.monotonic() if self._pending else _POLL
            timeout = min(max(due, 0.0), _POLL)
            try:
                msg = self._bus.recv(timeout=timeout)
            except can.CanError:
                return  # the bus was shut down under us
            now = time.monotonic()
            with self.lock:
                self.advance(now)
                if msg is not None:
                    self._handle(msg, now)
                self.serve(now)


class SimHostAdapter(can.BusABC):
    """The host's CAN adapter, simulated: a ``virtual`` bus on ``channel`` whose failures
    look like socketcan's (docs/ref/mit-can.md §3).

    :meth:`fail_sends` makes the next sends raise ``CanOperationError`` with ENOBUFS (the
    transmit queue is full: ``txqueuelen`` too small or no node ACKs); :meth:`set_down`
    makes ``send`` and ``recv`` raise ENETDOWN like a downed interface.
    """

    def __init__(self, channel: str, **kwargs: Any) -> None:
        self._inner = can.Bus(interface="virtual", channel=channel)
        self._failing = 0
        self._down = False
        super().__init__(channel=channel, **kwargs)
        self.channel_info = f"simulated host adapter on virtual channel {channel!r}"

    def fail_sends(self, count: int) -> None:
        """The next ``count`` sends fail with ENOBUFS."""
        self._failing = count

    def set_down(self, down: bool) -> None:
        self._down = down

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._down:
            raise can.CanOperationError("Failed to transmit: Network is down", errno.ENETDOWN)
        if self._failing > 0:
            self._failing -= 1
            raise can.CanOperationError(
                "Failed to transmit: No buffer space available", errno.ENOBUFS
            )
        self._inner.send(msg, timeout=timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._down:
            raise can.CanOperationError("Error receiving: Network is down", errno.ENETDOWN)
        return self._inner.recv(timeout=timeout), False

    def shutdown(self) -> None:
        super().shutdown()
        self._inner.shutdown()
