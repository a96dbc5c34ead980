"""Joint radians ↔ LX-224HV position units, and the per-tick MOVE_TIME_WRITE batch.

Implements the unit mapping of docs/ref/lx224hv.md §2 (0–1000 = 0–240°, 0.24° per unit) per joint:
``units = center_units + sign · angle / 0.24°``. The servo's own EEPROM angle offset
(bring-up) acts inside the servo; ``center_units`` is the software neutral on top of it.
Targets are clamped to the joint's limits, then to the servo's 0–1000 range.
:meth:`ServoJoint.to_units` is the definition for one joint; :class:`JointMap` does the
same for all joints of a bus at once (the tick's fast path, bit-identical) and hands the
units to :class:`~drivers.lx224.protocol.MoveBatch`, the one MOVE_TIME_WRITE encoder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivers.lx224.protocol import MOVE_TIME_MAX_MS, POSITION_MAX, UNIT_RAD, MoveBatch
from drivers.lx224.wire import MAX_SERVO_ID

FloatArray = npt.NDArray[np.float64]
_finite = math.isfinite


@dataclass(frozen=True, kw_only=True)
class ServoJoint:
    """One servo = one joint.

    ``servo_id`` 0–253; ``center_units`` the position (0–1000) at joint angle 0 rad;
    ``sign`` +1/−1, the mount sign: the sense of servo rotation for positive joint
    radians; ``lower`` < ``upper`` the joint limits [rad].
    """

    servo_id: int
    name: str
    center_units: int = 500
    sign: int = 1
    lower: float
    upper: float

    def __post_init__(self) -> None:
        where = f"servo joint {self.name!r}"
        if not 0 <= self.servo_id <= MAX_SERVO_ID:
            raise ValueError(f"{where}: servo_id {self.servo_id} outside 0..{MAX_SERVO_ID}")
        if not 0 <= self.center_units <= POSITION_MAX:
            raise ValueError(f"{where}: center_units {self.center_units} outside 0..1000")
        if self.sign not in (1, -1):
            raise ValueError(f"{where}: sign must be +1 or -1, not {self.sign}")
        if (
            not (math.isfinite(self.lower) and math.isfinite(self.upper))
            or self.lower >= self.upper
        ):
            raise ValueError(f"{where}: limits must be finite with lower < upper")

    def to_units(self, radians: float) -> int:
        """Joint angle [rad] → servo position units: clamped to the limits, mapped,
        rounded half to even, clamped to 0–1000. ValueError for a non-finite angle."""
        if not math.isfinite(radians):
            raise ValueError(f"servo joint {self.name!r}: non-finite target {radians}")
        q = min(max(radians, self.lower), self.upper)
        return min(max(round(self.center_units + self.sign * q / UNIT_RAD), 0), POSITION_MAX)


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
        self.sign = np.array([float(j.sign) for j in joints])
        self._mapping = tuple((j.lower, j.upper, j.center_units, j.sign) for j in joints)
        self._moves = MoveBatch(ids, time_ms)

    def to_units(self, radians: FloatArray) -> list[int]:
        """Joint radians → servo units, clamped to the joint limits and to 0–1000: exactly
        :meth:`ServoJoint.to_units` joint by joint (the same expressions, in one loop: for
        a bus's few servos numpy's per-call overhead costs more than it saves).
        ValueError, naming the joints, for non-finite targets."""
        values: list[float] = radians.tolist()
        units = []
        for (lower, upper, center, sign), x in zip(self._mapping, values, strict=True):
            if not _finite(x):
                bad = [name for name, y in zip(self.names, values, strict=True) if not _finite(y)]
                raise ValueError(f"non-finite joint targets for {bad}")
            q = lower if x < lower else upper if x > upper else x
            u = round(center + sign * q / UNIT_RAD)
            units.append(0 if u < 0 else POSITION_MAX if u > POSITION_MAX else u)
        return units

    def to_radians(self, units: npt.NDArray[np.float64]) -> FloatArray:
        """Servo units (NaN allowed) → joint radians."""
        result: FloatArray = (units - self.center) * UNIT_RAD * self.sign
        return result

    def encode_moves(self, radians: FloatArray) -> bytes:
        """Every servo's MOVE_TIME_WRITE for joint targets ``radians`` [rad, servo order],
        as one byte string (:meth:`to_units`, then ``MoveBatch.encode``)."""
        return self._moves.encode(self.to_units(radians))
