"""Ground profiles for the simulated robot: flat, and the paper's slope device (Fig. 17).

Heights are in metres as a function of the world x coordinate (the walking direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


class Terrain(Protocol):
    @property
    def name(self) -> str: ...

    def height(self, x: float) -> float:
        """Ground height [m] at world x [m]."""
        ...


@dataclass(frozen=True)
class Flat:
    name: str = "flat"

    def height(self, x: float) -> float:
        return 0.0


@dataclass(frozen=True)
class SlopeDevice:
    """Up-slope, platform, down-slope (paper §5.2, Fig. 17): 11°, 0.7 m, 0.5 m, 0.7 m.

    ``start`` is where the up-slope begins; the ramps' lengths are measured along the
    ground, so the platform stands ``0.7·sin(11°) ≈ 0.134 m`` high.
    """

    name: str = "slope"
    start: float = 0.6
    incline: float = math.radians(11.0)
    ramp_length: float = 0.7
    platform_length: float = 0.5

    @property
    def platform_height(self) -> float:
        return self.ramp_length * math.sin(self.incline)

    def height(self, x: float) -> float:
        run = self.ramp_length * math.cos(self.incline)
        top = self.platform_height
        s = x - self.start
        if s <= 0.0:
            return 0.0
        if s < run:
            return s * math.tan(self.incline)
        s -= run
        if s < self.platform_length:
            return top
        s -= self.platform_length
        if s < run:
            return top - s * math.tan(self.incline)
        return 0.0


TERRAINS: dict[str, Terrain] = {"flat": Flat(), "slope": SlopeDevice()}


def terrain_named(name: str) -> Terrain:
    try:
        return TERRAINS[name]
    except KeyError:
        raise ValueError(f"unknown terrain {name!r}; known: {', '.join(TERRAINS)}") from None
