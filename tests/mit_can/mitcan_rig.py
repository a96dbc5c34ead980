"""Test rig for the MIT CAN tests: real drivers against simulated motors on virtual buses.

A :class:`Leg` is one bus: the host's bus (the driver's), the motors' bus (the sim's) and a
spy bus that sees every frame of both, in order. A :class:`Rig` is several legs; the
``rig`` fixture (conftest.py) builds them on fresh channels and tears them down.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import can
import numpy as np

from drivers.mit_can import MitCanDriver, MotorJoint
from drivers.mit_can.codec import parse_special, unpack_command
from sim_stub.mit_motor import SimMitMotors

DT = 0.002  # [s] the quadruped's 500 Hz tick


def leg_joints(prefix: str = "leg0") -> list[MotorJoint]:
    """Mini Cheetah-like leg: abad, hip, knee with IDs 1, 2, 3 (Table VIII limits)."""
    return [
        MotorJoint(1, f"{prefix}_abad", -0.5, 0.5, kp=40.0, kd=1.0),
        MotorJoint(2, f"{prefix}_thigh", -1.0, 3.5, kp=40.0, kd=1.0, sign=-1),
        MotorJoint(3, f"{prefix}_knee", -2.6, -0.6, kp=40.0, kd=1.0, zero_offset=-2.6),
    ]


@dataclass
class Leg:
    channel: str
    host: can.BusABC
    device: can.BusABC
    spy: can.BusABC
    driver: MitCanDriver
    sim: SimMitMotors
    frames: list[can.Message] = field(default_factory=list)

    def spied(self) -> list[can.Message]:
        """Every frame seen on the bus since the last call (both directions, in order)."""
        new = []
        while (msg := self.spy.recv(timeout=0)) is not None:
            new.append(msg)
        self.frames += new
        return new

    def hold(self) -> np.ndarray:
        """The measured positions clamped into limits: a target that moves nothing."""
        lo = np.array([j.lower for j in self.driver.joints])
        hi = np.array([j.upper for j in self.driver.joints])
        return np.clip(np.nan_to_num(self.driver.positions), lo, hi)


class Rig:
    """Several legs plus helpers to run ticks and sequences on them."""

    def __init__(self, legs: Sequence[Leg]) -> None:
        self.legs = list(legs)

    def tick(self, now: float, targets: Sequence[np.ndarray] | None = None) -> None:
        """One control tick on every bus: collect, send, then the motors run to ``now``."""
        for i, leg in enumerate(self.legs):
            leg.driver.collect(now)
            if leg.driver.enabled:
                q = leg.hold() if targets is None else targets[i]
                leg.driver.send(q, np.zeros(len(q)), now)
        for leg in self.legs:
            leg.sim.step(now)

    def run(self, start: float, ticks: int, targets: Sequence[np.ndarray] | None = None) -> float:
        now = start
        for k in range(ticks):
            now = start + k * DT
            self.tick(now, targets)
        return now + DT

    def enable(self, ramp: float = 0.02) -> None:
        """Enable every leg with its sim serving from a thread, then back to step mode."""
        for leg in self.legs:
            leg.sim.start()
            try:
                leg.driver.enable(timeout=0.5, ramp=ramp)
            finally:
                leg.sim.close()


RigFactory = Callable[..., Rig]


def commands_to(frames: Sequence[can.Message], can_id: int) -> list[can.Message]:
    """The host's frames addressed to ``can_id`` (commands and special frames)."""
    return [f for f in frames if not f.is_error_frame and f.arbitration_id == can_id]


def describe(frame: can.Message, joint: MotorJoint) -> str:
    """A frame as a short word: ENTER / EXIT / ZERO or ``cmd kp=…`` (for sequence tests)."""
    special = parse_special(bytes(frame.data))
    if special is not None:
        return {0xFC: "ENTER", 0xFD: "EXIT", 0xFE: "ZERO"}[special]
    cmd = unpack_command(joint.motor_limits, bytes(frame.data))
    return f"cmd kp={cmd.kp:.1f} kd={cmd.kd:.2f} t={cmd.torque:+.2f}"
