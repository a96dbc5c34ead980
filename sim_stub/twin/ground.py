"""Ground for the physics twin: flat, the paper's slope device (Fig. 17), rough from a seed.

Each ground is MJCF (geoms in the world body, assets) plus the height it has under a world
point, which :mod:`sim_stub.twin.model` uses to set a robot down on it. Ground geoms take
part in contacts only with the robot (``contype`` 0, ``conaffinity`` 1).

- ``flat``: an infinite plane at z = 0.
- ``slope``: the plane plus the device of :class:`sim_stub.terrain.SlopeDevice` (11°
  up-ramp 0.7 m, platform 0.5 m, down-ramp 0.7 m, so 0.134 m high) as three boxes across
  the walking direction. The paper gives a device 0.5 m wide; here it is
  ``SLOPE_WIDTH`` wide so that a robot that drifts sideways still crosses it.
- ``rough``: a height field of smoothed uniform noise drawn from ``seed``, ``relief``
  metres from lowest to highest point (the caller scales it to the robot), spaced
  ``ROUGH_CELL`` apart over ``ROUGH_EXTENT`` around the origin, mean height zero.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_stub.terrain import SlopeDevice

FloatArray = npt.NDArray[np.float64]

GROUNDS = ("flat", "slope", "rough")
SLOPE_WIDTH = 4.0  # [m] across y
ROUGH_EXTENT = 8.0  # [m] half side of the rough square
ROUGH_CELL = 0.05  # [m] between height samples
_SLAB = 0.2  # [m] thickness of the slope boxes
_FRICTION = "1.0 0.005 0.0001"


@dataclass(frozen=True)
class Ground:
    """One ground: its name, MJCF parts, and heights for setting a robot down."""

    name: str
    seed: int
    relief: float  # [m] rough: lowest to highest point; 0 otherwise
    heights: FloatArray | None = None  # rough: (n, n) grid, row = y, column = x [m]

    def height(self, x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
        """Ground height [m] under world points (x, y) [m] (arrays broadcast)."""
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.name == "slope":
            return np.interp(xs, *_slope_profile())
        if self.heights is None:
            return np.zeros(xs.shape)
        h = self.heights
        top = h.shape[0] - 1.000001
        u = np.clip((xs + ROUGH_EXTENT) / ROUGH_CELL, 0.0, top)
        v = np.clip((ys + ROUGH_EXTENT) / ROUGH_CELL, 0.0, top)
        j, i = u.astype(np.intp), v.astype(np.intp)
        fu, fv = u - j, v - i
        low = h[i, j] * (1 - fu) + h[i, j + 1] * fu
        high = h[i + 1, j] * (1 - fu) + h[i + 1, j + 1] * fu
        out: FloatArray = low * (1 - fv) + high * fv
        return out

    def add_to(self, asset: ET.Element, world: ET.Element) -> None:
        """Append this ground's assets and geoms to an MJCF tree."""
        ground = {"contype": "0", "conaffinity": "1", "friction": _FRICTION, "rgba": ".55 .6 .55 1"}
        if self.name != "rough":
            ET.SubElement(world, "geom", name="ground", type="plane", size="0 0 0.05",
                          attrib=ground)
        if self.name == "slope":
            _add_slope(world, ground)
        elif self.heights is not None:
            _add_rough(asset, world, ground, self.heights)


def make_ground(name: str, seed: int = 0, relief: float = 0.0) -> Ground:
    """The ground called ``name`` (one of :data:`GROUNDS`); ``seed`` and ``relief`` [m]
    shape the rough one and are ignored by the others."""
    if name not in GROUNDS:
        raise ValueError(f"unknown terrain {name!r}; known: {', '.join(GROUNDS)}")
    if name != "rough":
        return Ground(name, seed, 0.0)
    if not relief > 0.0:
        raise ValueError(f"rough ground needs a relief > 0 m, got {relief!r}")
    return Ground(name, seed, relief, _rough_heights(seed, relief))


def _rough_heights(seed: int, relief: float) -> FloatArray:
    n = round(2 * ROUGH_EXTENT / ROUGH_CELL) + 1
    noise = np.random.default_rng(seed).uniform(-1.0, 1.0, (n, n))
    # Three passes of a 5-point box blur: bumps about 0.15–0.3 m across.
    kernel = np.ones(5) / 5.0
    for _ in range(3):
        noise = np.apply_along_axis(np.convolve, 0, noise, kernel, mode="same")
        noise = np.apply_along_axis(np.convolve, 1, noise, kernel, mode="same")
    noise -= noise.min()
    heights: FloatArray = noise * (relief / noise.max())
    return heights - heights.mean()


def _slope_profile() -> tuple[list[float], list[float]]:
    """Corners (x, z) [m] of the slope device's profile, for :func:`numpy.interp`."""
    device = SlopeDevice()
    run = device.ramp_length * math.cos(device.incline)
    top = device.platform_height
    x0 = device.start
    return ([x0, x0 + run, x0 + run + device.platform_length,
             x0 + 2 * run + device.platform_length], [0.0, top, top, 0.0])


def _add_slope(world: ET.Element, ground: dict[str, str]) -> None:
    device = SlopeDevice()
    run = device.ramp_length * math.cos(device.incline)
    top = device.platform_height
    half = f"{{}} {SLOPE_WIDTH / 2} {_SLAB / 2}"
    # A ramp box's top face spans the ramp; its centre sits half a slab below that face.
    for name, start, sign in (("up_ramp", device.start, 1.0),
                              ("down_ramp", device.start + run + device.platform_length, -1.0)):
        mid_x, mid_z = start + run / 2, top / 2
        nx, nz = -sign * math.sin(device.incline), math.cos(device.incline)
        ET.SubElement(
            world, "geom", name=name, type="box",
            size=half.format(device.ramp_length / 2),
            pos=f"{mid_x - nx * _SLAB / 2} 0 {mid_z - nz * _SLAB / 2}",
            euler=f"0 {-sign * device.incline} 0", attrib=ground,
        )
    ET.SubElement(
        world, "geom", name="platform", type="box",
        size=half.format(device.platform_length / 2),
        pos=f"{device.start + run + device.platform_length / 2} 0 {top - _SLAB / 2}",
        attrib=ground,
    )


def _add_rough(asset: ET.Element, world: ET.Element, ground: dict[str, str],
               heights: FloatArray) -> None:
    low, high = float(heights.min()), float(heights.max())
    n = heights.shape[0]
    # MuJoCo normalises the elevation to [0, 1] and scales it by size[2]; its first
    # elevation row is the one at the largest y.
    elevation = " ".join(f"{v:.9g}" for v in (heights[::-1] - low).ravel())
    ET.SubElement(asset, "hfield", name="rough", nrow=str(n), ncol=str(n),
                  size=f"{ROUGH_EXTENT} {ROUGH_EXTENT} {high - low} 0.1",
                  elevation=elevation)
    ET.SubElement(world, "geom", name="ground", type="hfield", hfield="rough",
                  pos=f"0 0 {low}", attrib=ground)
