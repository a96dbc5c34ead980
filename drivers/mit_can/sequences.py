"""Safe enable / disable / zero sequences for MIT-protocol motors (issue 4, docs/ref/mit-can.md §1).

They block and run outside the control tick (start-up, shutdown, calibration), frame by
frame through :meth:`Link.transact`, which sends one frame per motor of the bus and waits
for the replies. The reasoning behind each step:

- **enable**: a command with zero gains goes out first, in MENU state. It reads every
  motor's state and overwrites the last stored command, which the firmware would otherwise
  replay on entering motor mode (DFKI's "initial kick"). A joint found outside its limits
  (a lost zero) refuses to arm. Then 0xFC, and the gains ramp from zero to the walking
  gains while the target holds the measured position, so nothing jumps.
- **disable**: zero torque and gains first (else the motor keeps its last command), then
  0xFD.
- **zero**: 0xFE is honoured only in MENU state, so 0xFD goes first; the motor then goes
  quiet for up to about a second and is polled (with 0xFD, harmless in any state) until it
  answers at its new zero.

Any failure leaves the motors disarmed and raises :class:`~drivers.errors.DeviceTimeoutError`
(a motor did not answer) or :class:`~drivers.errors.DeviceInitError` (it answered wrongly).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import numpy.typing as npt

from drivers.errors import DeviceError, DeviceInitError, DeviceTimeoutError
from drivers.mit_can.codec import Special, special_frame
from drivers.mit_can.health import DriverHealth
from drivers.mit_can.models import MotorJoint

ENABLE_LIMIT_MARGIN = 0.1  # [rad] how far outside its limits a joint may be and still arm
RAMP_STEP = 0.01  # [s] period of the gain ramp's commands
ZERO_POLL = 0.05  # [s] period of the polls while a motor re-zeroes
ZERO_TOLERANCE = 0.02  # [rad] |motor position| that counts as "at the new zero"

_ENTER = special_frame(Special.ENTER_MOTOR_MODE)
_EXIT = special_frame(Special.EXIT_MOTOR_MODE)
_SET_ZERO = special_frame(Special.SET_ZERO)


class Link(Protocol):
    """What the sequences need from a driver (:class:`~drivers.mit_can.MitCanDriver`)."""

    name: str
    joints: tuple[MotorJoint, ...]

    @property
    def positions(self) -> npt.NDArray[np.float64]: ...

    @property
    def health(self) -> DriverHealth: ...

    def command_frame(
        self, index: int, *, position: float, velocity: float, kp: float, kd: float, torque: float
    ) -> bytes: ...

    def transact(self, frames: Sequence[bytes], timeout: float) -> list[bool]: ...

    def forget_positions(self) -> None: ...


def enable(link: Link, timeout: float, ramp: float) -> None:
    """Read state with zero gains, check faults and limits, enter motor mode, ramp gains.

    ``timeout`` [s] bounds each wait for replies, ``ramp`` [s] the gain ramp.
    """
    _check_durations(timeout=timeout, ramp=ramp)
    _require(link, idle_frames(link), timeout, "reading state with zero gains")
    _check_faults(link, "before enabling")
    _check_in_limits(link)
    try:
        _require(link, [_ENTER] * len(link.joints), timeout, "entering motor mode")
        _check_faults(link, "on entering motor mode")
        hold = [_hold(link, i) for i in range(len(link.joints))]
        steps = max(1, math.ceil(ramp / RAMP_STEP))
        start = time.monotonic()
        for k in range(1, steps + 1):
            f = k / steps
            frames = [
                link.command_frame(
                    i, position=hold[i], velocity=0.0, kp=f * j.kp, kd=f * j.kd, torque=0.0
                )
                for i, j in enumerate(link.joints)
            ]
            _require(link, frames, timeout, f"ramping the gains ({f:.0%})")
            _check_faults(link, "while ramping the gains")
            time.sleep(max(0.0, start + k * RAMP_STEP - time.monotonic()))
    except DeviceError:
        _disarm(link, timeout)
        raise


def disable(link: Link, timeout: float) -> None:
    """Zero torque and gains, then exit motor mode; every motor must confirm the exit."""
    _check_durations(timeout=timeout)
    link.transact(idle_frames(link), timeout)
    answered = link.transact([_EXIT] * len(link.joints), timeout)
    _raise_if_silent(link, answered, timeout, "exiting motor mode")


def zero(link: Link, timeout: float) -> None:
    """Exit motor mode, set zero, and wait up to ``timeout`` [s] for every motor to
    answer again at its new zero. Afterwards the motors are in MENU state (disarmed)."""
    _check_durations(timeout=timeout)
    n = len(link.joints)
    _require(link, [_EXIT] * n, min(timeout, 0.5), "exiting motor mode before zeroing")
    link.transact([_SET_ZERO] * n, 0.0)
    deadline = time.monotonic() + timeout
    answered, done = [False] * n, [False] * n
    while not all(done) and time.monotonic() < deadline:
        poll_end = time.monotonic() + ZERO_POLL
        link.forget_positions()
        answered = link.transact([_EXIT] * n, ZERO_POLL)
        positions = link.positions
        for i, j in enumerate(link.joints):
            at_zero = abs(j.to_motor(float(positions[i]))) < ZERO_TOLERANCE
            done[i] = done[i] or (answered[i] and at_zero)
        time.sleep(max(0.0, poll_end - time.monotonic()))
    if all(done):
        return
    _raise_if_silent(
        link,
        [a or d for a, d in zip(answered, done, strict=True)],
        timeout,
        "coming back from zeroing",
    )
    wrong = [
        f"{j.name} (CAN ID {j.can_id}) at {j.to_motor(float(p)):+.3f} rad"
        for j, p, d in zip(link.joints, link.positions, done, strict=True)
        if not d
    ]
    raise DeviceInitError(f"{link.name}: did not take the new zero: {', '.join(wrong)}")


# --- helpers -------------------------------------------------------------------------


def _check_durations(**durations: float) -> None:
    for name, value in durations.items():
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value!r}")


def _hold(link: Link, index: int) -> float:
    """Where motor ``index`` is, in joint radians, clamped into its limits."""
    j = link.joints[index]
    q = float(link.positions[index])
    if math.isnan(q):
        q = 0.5 * (j.lower + j.upper)
    return min(max(q, j.lower), j.upper)


def idle_frames(link: Link) -> list[bytes]:
    """Zero gains and torque: the motor applies no torque whatever it measures."""
    return [
        link.command_frame(i, position=_hold(link, i), velocity=0.0, kp=0.0, kd=0.0, torque=0.0)
        for i in range(len(link.joints))
    ]


def _require(link: Link, frames: Sequence[bytes], timeout: float, what: str) -> None:
    _raise_if_silent(link, link.transact(frames, timeout), timeout, what)


def _raise_if_silent(link: Link, answered: Sequence[bool], timeout: float, what: str) -> None:
    silent = [j for j, a in zip(link.joints, answered, strict=True) if not a]
    if not silent:
        return
    health = {m.can_id: m for m in link.health.motors}
    parts = []
    for j in silent:
        text = f"{j.name} (CAN ID {j.can_id})"
        if health[j.can_id].malformed:
            text += f" [{health[j.can_id].malformed} replies not {j.reply_length} bytes long]"
        parts.append(text)
    raise DeviceTimeoutError(
        f"{link.name}: no reply from {', '.join(parts)} within {timeout} s while {what}"
    )


def _check_faults(link: Link, when: str) -> None:
    faults = [
        f"{m.name} (CAN ID {m.can_id}) reports {m.fault} (error {m.error_code})"
        for m in link.health.motors
        if m.fault is not None
    ]
    if faults:
        raise DeviceInitError(f"{link.name}: {when}: {'; '.join(faults)}")


def _check_in_limits(link: Link) -> None:
    bad = [
        f"{j.name} at {q:+.3f} rad, limits [{j.lower}, {j.upper}]"
        for j, q in zip(link.joints, link.positions.tolist(), strict=True)
        if not j.lower - ENABLE_LIMIT_MARGIN <= q <= j.upper + ENABLE_LIMIT_MARGIN
    ]
    if bad:
        raise DeviceInitError(
            f"{link.name}: refusing to enable, joints outside their limits (is the zero "
            f"lost?): {'; '.join(bad)}"
        )


def _disarm(link: Link, timeout: float) -> None:
    """Best effort after a failed enable: zero torque, then exit motor mode."""
    link.transact(idle_frames(link), timeout)
    link.transact([_EXIT] * len(link.joints), timeout)
