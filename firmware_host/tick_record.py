"""One frozen record per tick: what the loop did, for the links, the recorder and replay.

The loop builds a :class:`TickRecord` once, at the end of the tick (docs/design.md §2 step
6), and hands it to :class:`~firmware_host.service_io.ServiceLinks`; replay rebuilds the
same record from a recording (:func:`firmware_host.replay.records`). Telemetry payloads
and recorded ticks are built from records only (:mod:`firmware_host.telemetry`), so live
telemetry, recordings and replay cannot drift apart.

Arrays are the tick's own (fresh each tick, never written again by the loop); consumers
read them within the tick and copy what they keep.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from controllers.locomotion import Attitude, GaitCommand
from firmware_host.recording.records import RecordLayout

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Pose = tuple[float, float, float, float, float, float]
"""The body in the world: x, y, z [m], roll, pitch, yaw [rad]."""


class LegStates(NamedTuple):
    """The CPG per leg (L values, layout order): network phase [rad] in [0, 2π), thigh
    amplitude r and offset c [CPG units], vestibular feed [rad] (Eq. 12), support (bool);
    the preset in force and its filtered duty factor β (Eq. 4)."""

    gait: str
    phase: FloatArray
    amplitude: FloatArray
    offset: FloatArray
    feed: FloatArray
    support: BoolArray
    duty: float


class TickRecord(NamedTuple):
    """One control tick (immutable: a named tuple, built in a fifth of a frozen dataclass's
    time, which sets each of its fields through ``object.__setattr__``).

    ``t``, ``dt`` [s] service time and the real elapsed time handed to the controller;
    ``lateness_us`` [µs] from deadline to wake-up. ``command`` is the operator's command in
    force; ``stepped`` says whether the controller ran on it this tick (its ``walking``
    then says whether it walked or stood, and False when it did not run). ``attitude``
    [rad] is the IMU's, None while stale; the controller was given it when ``stepped``.
    ``target`` [rad] what left the safety stage, ``measured`` [rad] (NaN: not measured),
    J values in layout order. ``pose`` the body in the world when something knows it (a
    simulation), else None. ``faults`` the active faults as the status carries them.
    ``legs`` is None on a tick no one needs them (no recorder and the ``cpg`` stream not
    due): they cost a dozen numpy calls, the rest of the record next to nothing.
    ``layout`` names the robot, its joints and legs (one object for the whole run).
    """

    layout: RecordLayout
    tick: int
    t: float
    dt: float
    lateness_us: float
    mode: str
    command: GaitCommand
    stepped: bool
    attitude: Attitude | None
    target: FloatArray
    measured: FloatArray
    legs: LegStates | None
    pose: Pose | None
    faults: tuple[Mapping[str, object], ...]
