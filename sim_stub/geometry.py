"""Leg geometry of the two simulated robots, built from which joint drives which leg.

Dimensions are plausible for the paper's robots, not measured from them: the hexapod is
a regular hexagon with legs on its six vertices (§2, Fig. 2a); the quadruped follows
Table VIII's footprint (1126 × 467 mm) with two 0.35 m leg segments, which puts the body
about 0.58 m above the ground at the neutral pose (1.2 / −2.0 rad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from controllers.layout import Position, Side
from sim_stub.plant import LegGeometry

HEXAPOD_BODY_RADIUS = 0.12  # [m] centre to thigh axis
HEXAPOD_SEGMENTS = (0.045, 0.075, 0.13)  # coxa, femur, tibia [m]
QUADRUPED_HALF_LENGTH = 0.45  # [m] centre to hip, along x
QUADRUPED_HALF_WIDTH = 0.20  # [m] centre to hip, along y
QUADRUPED_SEGMENTS = (0.35, 0.35)  # thigh, shank [m]

_HEXAPOD_VERTEX = {"front": 30.0, "middle": 90.0, "rear": 150.0}  # degrees, left side


@dataclass(frozen=True)
class LegJoints:
    """Which joints (indices into the joint vector) drive one leg, and their scaling."""

    name: str
    side: Side
    position: Position
    thigh: int
    knee: int
    ankle: int | None
    neutral: tuple[float, ...]  # thigh, knee[, ankle] [rad]
    direction: tuple[float, ...]  # thigh, knee[, ankle]


def build_legs(
    kind: Literal["hexapod", "quadruped"], legs: Sequence[LegJoints]
) -> tuple[LegGeometry, ...]:
    """Leg geometries for ``kind`` with the joints of ``legs``."""
    out = []
    for leg in legs:
        side = 1.0 if leg.side == "left" else -1.0
        if kind == "hexapod":
            if leg.ankle is None:
                raise ValueError(f"hexapod leg {leg.name!r} needs an ankle joint")
            angle = math.radians(_HEXAPOD_VERTEX[leg.position]) * side
            mount = (HEXAPOD_BODY_RADIUS * math.cos(angle), HEXAPOD_BODY_RADIUS * math.sin(angle))
            out.append(
                LegGeometry(
                    leg.name,
                    "yaw",
                    side,
                    mount,
                    angle,
                    HEXAPOD_SEGMENTS,
                    leg.thigh,
                    leg.knee,
                    leg.ankle,
                    leg.neutral,
                    leg.direction,
                )
            )
        else:
            if leg.position == "middle":
                raise ValueError(f"quadruped leg {leg.name!r} cannot be in the middle")
            x = QUADRUPED_HALF_LENGTH * (1.0 if leg.position == "front" else -1.0)
            mount = (x, QUADRUPED_HALF_WIDTH * side)
            out.append(
                LegGeometry(
                    leg.name,
                    "pitch",
                    side,
                    mount,
                    side * math.pi / 2,
                    QUADRUPED_SEGMENTS,
                    leg.thigh,
                    leg.knee,
                    None,
                    leg.neutral[:2],
                    leg.direction[:2],
                )
            )
    return tuple(out)
