"""Motor-model limit table and the per-joint description of an MIT-protocol actuator.

The ranges are firmware configuration (``user_config.h`` in flash), not protocol constants,
and published tables disagree (docs/ref/mit-can.md §1 "Limits per model"); every joint can override
its model's entry with its own :class:`MotorLimits`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

MAX_CAN_ID = 127  # the firmware's serial menu accepts IDs 0–127 (fsm.c)
MIN_CAN_ID = 1  # ID 0 is CAN_MASTER, the host (docs/ref/mit-can.md §1)


@dataclass(frozen=True)
class MotorLimits:
    """Symmetric firmware ranges of one motor.

    Position ±``p_max`` [rad], velocity ±``v_max`` [rad/s], torque ±``t_max`` [N·m],
    kp in [0, ``kp_max``] [N·m/rad], kd in [0, ``kd_max``] [N·m·s/rad].
    """

    p_max: float
    v_max: float
    t_max: float
    kp_max: float = 500.0
    kd_max: float = 5.0

    def __post_init__(self) -> None:
        for field in ("p_max", "v_max", "t_max", "kp_max", "kd_max"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"MotorLimits.{field} must be finite and > 0, got {value!r}")


#: Common MIT-mode motors (docs/ref/mit-can.md §1). AK80-6 is the V2 firmware; AK80-9 takes
#: TMotorCANControl's 50 rad/s; Mini Cheetah is Katz's ArduPilot-documented build.
#: Table-VIII is the paper's quadruped joint (Table VIII: 210 N·m maximum instantaneous
#: torque; the paper names no motor), with the wider gain ranges that MIT-mode firmware
#: of larger actuators encodes (kp 0–5000, kd 0–100).
MODELS: Mapping[str, MotorLimits] = MappingProxyType(
    {
        "AK80-6": MotorLimits(p_max=12.5, v_max=76.0, t_max=12.0),
        "AK80-9": MotorLimits(p_max=12.5, v_max=50.0, t_max=18.0),
        "AK10-9": MotorLimits(p_max=12.5, v_max=50.0, t_max=65.0),
        "AK70-10": MotorLimits(p_max=12.5, v_max=50.0, t_max=25.0),
        "Mini Cheetah": MotorLimits(p_max=12.5, v_max=65.0, t_max=18.0),
        "Table-VIII": MotorLimits(p_max=12.5, v_max=20.0, t_max=210.0, kp_max=5000.0,
                                  kd_max=100.0),
    }
)


def limits_for(model: str) -> MotorLimits:
    """The table entry for ``model``; an unknown name raises ``ValueError`` listing them."""
    try:
        return MODELS[model]
    except KeyError:
        allowed = ", ".join(sorted(MODELS))
        raise ValueError(f"unknown motor model {model!r}; allowed: {allowed}") from None


@dataclass(frozen=True)
class MotorJoint:
    """One joint driven by one MIT-protocol motor.

    ``can_id`` is the motor's CAN_ID (1–127). Joint and motor frames are related by
    ``joint = zero_offset + sign · motor``: ``sign`` (±1) flips the axis and
    ``zero_offset`` [rad] is the joint angle at the motor's zero. ``lower`` / ``upper``
    [rad] are joint limits; no position target outside them is ever sent. ``kp``
    [N·m/rad] and ``kd`` [N·m·s/rad] are the walking gains. ``reply_length`` is 6 (Katz
    firmware) or 8 (CubeMars, adds temperature and error code). ``limits`` overrides the
    ranges of ``model``.
    """

    can_id: int
    name: str
    lower: float
    upper: float
    kp: float
    kd: float
    model: str = "AK80-9"
    sign: int = 1
    zero_offset: float = 0.0
    reply_length: int = 8
    limits: MotorLimits | None = None

    def __post_init__(self) -> None:
        where = f"joint {self.name!r} (CAN ID {self.can_id})"
        if not MIN_CAN_ID <= self.can_id <= MAX_CAN_ID:
            raise ValueError(f"{where}: can_id must be {MIN_CAN_ID}–{MAX_CAN_ID}")
        if self.sign not in (1, -1):
            raise ValueError(f"{where}: sign must be +1 or -1, got {self.sign!r}")
        if self.reply_length not in (6, 8):
            raise ValueError(f"{where}: reply_length must be 6 or 8, got {self.reply_length!r}")
        values = (self.lower, self.upper, self.kp, self.kd, self.zero_offset)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where}: limits, gains and zero_offset must be finite")
        if not self.lower < self.upper:
            raise ValueError(f"{where}: lower {self.lower} must be below upper {self.upper}")
        limits = self.motor_limits  # raises for an unknown model
        if not 0.0 <= self.kp <= limits.kp_max:
            raise ValueError(f"{where}: kp {self.kp} outside 0–{limits.kp_max} N·m/rad")
        if not 0.0 <= self.kd <= limits.kd_max:
            raise ValueError(f"{where}: kd {self.kd} outside 0–{limits.kd_max} N·m·s/rad")
        lo, hi = sorted((self.to_motor(self.lower), self.to_motor(self.upper)))
        if lo < -limits.p_max or hi > limits.p_max:
            raise ValueError(
                f"{where}: joint limits [{self.lower}, {self.upper}] rad map to motor "
                f"[{lo:.3f}, {hi:.3f}] rad, outside the motor's ±{limits.p_max} rad"
            )

    @property
    def motor_limits(self) -> MotorLimits:
        """The ranges in force: ``limits`` if given, else the model's table entry."""
        return self.limits if self.limits is not None else limits_for(self.model)

    def to_motor(self, joint_position: float) -> float:
        """Joint angle [rad] → motor position [rad]."""
        return self.sign * (joint_position - self.zero_offset)

    def to_joint(self, motor_position: float) -> float:
        """Motor position [rad] → joint angle [rad]."""
        return self.zero_offset + self.sign * motor_position
