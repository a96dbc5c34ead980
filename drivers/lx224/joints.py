"""Joint radians ↔ LX-224HV position units, and the per-tick MOVE_TIME_WRITE batch.

Implements the unit mapping of docs/ref/lx224hv.md §2 (0–1000 = 0–240°, 0.24° per unit) per joint:
``units = center_units + direction · angle / 0.24°``. The servo's own EEPROM angle offset
(bring-up) acts inside the servo; ``center_units`` is the software neutral on top of it.
Targets are clamped to the joint's limits, then to the servo's 0–1000 range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivers.lx224.protocol import (
    MOVE_TIME_MAX_MS,
    POSITION_MAX,
    UNIT_RAD,
    Command,
)
from drivers.lx224.wire import MAX_SERVO_ID

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class ServoJoint:
    """One servo = one joint.

    ``servo_id`` 0–253; ``center_units`` the position (0–1000) at joint angle 0 rad;
    ``direction`` +1/−1, the sense of servo rotation for positive joint radians;
    ``lower`` < ``upper`` the joint limits [rad].
    """

    servo_id: int
    name: str
    center_units: int = 500
    direction: int = 1
    lower: float
    upper: float

    def __post_init__(self) -> None:
        where = f"servo joint {self.name!r}"
        if not 0 <= self.servo_id <= MAX_SERVO_ID:
            raise ValueError(f"{where}: servo_id {self.servo_id} outside 0..{MAX_SERVO_ID}")
        if not 0 <= self.center_units <= POSITION_MAX:
            raise ValueError(f"{where}: center_units {self.center_units} outside 0..1000")
        if self.direction not in (1, -1):
            raise ValueError(f"{where}: direction must be +1 or -1, not {self.direction}")
        if (
            not (math.isfinite(self.lower) and math.isfinite(self.upper))
            or self.lower >= self.upper
        ):
            raise ValueError(f"{where}: limits must be finite with lower < upper")


class JointMap:
    """Vectorised conversions for an ordered set of joints (arrays have shape (n,))."""

    def __init__(self, joints: Sequence[ServoJoint], move_time_s: float) -> None:
        if not joints:
            raise ValueError("a servo bus needs at least one joint")
        ids = [j.servo_id for j in joints]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"servo IDs used twice on one bus: {duplicates}")
        time_ms = round(move_time_s * 1000.0)
        if not 0 <= time_ms <= MOVE_TIME_MAX_MS:
            raise ValueError(f"move time {move_time_s} s outside 0..30 s")
        self.joints = tuple(joints)
        self.ids = tuple(ids)
        self.names = tuple(j.name for j in joints)
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.center = np.array([float(j.center_units) for j in joints])
        self.direction = np.array([float(j.direction) for j in joints])
        self._scale = self.direction / UNIT_RAD
        n = len(joints)
        template = np.zeros((n, 10), dtype=np.int64)
        template[:, 0:2] = 0x55
        template[:, 2] = ids
        template[:, 3] = 7
        template[:, 4] = int(Command.MOVE_TIME_WRITE)
        template[:, 7] = time_ms & 0xFF
        template[:, 8] = time_ms >> 8
        self._template = template
        self._fixed_sum = template[:, 2:5].sum(axis=1) + template[:, 7] + template[:, 8]

    def to_units(self, radians: FloatArray) -> npt.NDArray[np.int64]:
        """Joint radians → servo units, clamped to the joint limits and to 0–1000."""
        clamped = np.minimum(np.maximum(radians, self.lower), self.upper)
        units = np.rint(self.center + clamped * self._scale)
        return np.minimum(np.maximum(units, 0), POSITION_MAX).astype(np.int64)

    def to_radians(self, units: npt.NDArray[np.float64]) -> FloatArray:
        """Servo units (NaN allowed) → joint radians."""
        result: FloatArray = (units - self.center) * UNIT_RAD * self.direction
        return result

    def encode_moves(self, units: npt.NDArray[np.int64]) -> bytes:
        """All MOVE_TIME_WRITE frames for ``units`` in servo order, as one byte string."""
        frames = self._template.copy()
        lo = units & 0xFF
        hi = units >> 8
        frames[:, 5] = lo
        frames[:, 6] = hi
        frames[:, 9] = 0xFF - ((self._fixed_sum + lo + hi) & 0xFF)
        return frames.astype(np.uint8).tobytes()
