"""Closed-loop episodes in the physics twin: a whole population per controller call.

:func:`run_episodes` is what the tuner (§4.2, §5.2) and the paper experiments call. It
builds the robot's layout and gait presets (:mod:`controllers.layout`,
:mod:`controllers.gaits`), its twin (:mod:`sim_stub.twin`) on the requested ground, and
runs ``batch`` individuals in lock-step for ``duration`` seconds:

    per control tick (the shipped descriptions' rates: hexapod 50 Hz, quadruped 250 Hz)
      attitude (batch, 3) from each twin's trunk  →  ONE batched Locomotion.step
      →  joint targets (and velocity feed-forward)  →  all twins step 1/rate s

Every individual starts at rest on the ground in the gait's stand pose, at the origin,
facing +x, walking the gait from the first tick (its amplitudes rise through the CPG
filters of Eq. 1). With ``feedback`` the controller gets each twin's attitude (Eq. 11–13)
as the robot's IMU delivers it, milliseconds late (:mod:`calibration.sensing`);
``gains`` arrays of shape (batch,) give each individual its own k_p, k_r, k_y, and None
uses the shipped description's gains (:func:`shipped_gaits`). There is no wall clock and
no randomness besides ``seed``, which draws the rough ground (and changes nothing on
flat or slope ground), so a call is deterministic. ``controller`` "matsuoka" runs the
baseline of :mod:`controllers.matsuoka` (§5.4) in place of GD-CPG, with the same
frequency, amplitude and phase targets; it has no vestibular feedback (it ignores the
attitude), so ``gains`` must be None. For the robust tuning's scenarios
(:mod:`calibration.scenarios`) ``payload`` [kg] adds a point mass at the trunk's centre
of mass, and ``push`` = (t [s], Δv [m/s]) pushes every trunk to its left by Δv at t
(as :mod:`calibration.push_rough` does); ``threads`` is MuJoCo's for the batch (default
one per CPU; a Ray worker that has one CPU passes 1), which changes no result.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from calibration.sensing import SHIPPED_IMU, ImuTiming, SensedTwins
from controllers.gaits import GaitPreset, gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import FeedbackGains, GaitCommand, Locomotion
from controllers.matsuoka import Matsuoka
from sim_stub.geometry import Body, LegJoints, PdJoint, Servo, build_legs
from sim_stub.twin.batch import TwinBatch
from sim_stub.twin.model import TwinModel, build_twin

FloatArray = npt.NDArray[np.float64]
Robot = Literal["hexapod", "quadruped"]

CONTROL_RATE_HZ: dict[str, float] = {"hexapod": 50.0, "quadruped": 250.0}

# The shipped quadruped description's [feedback.GAIT] tables, the gains `gaitd tune` found
# in the twin (the command that produced each is beside it there); a test pins the two
# together. A gait not listed keeps its preset's Table IV / V / VII gains.
SHIPPED_FEEDBACK: dict[str, dict[str, FeedbackGains]] = {
    "hexapod": {},
    "quadruped": {"walk-rg": FeedbackGains(1.9829, 4.7947, 0.4531)},
}


def shipped_gaits(robot: Robot) -> dict[str, GaitPreset]:
    """The presets of ``robot`` with the shipped description's feedback gains, as the
    service builds them (:func:`firmware_host.app.build_locomotion`)."""
    gaits = gaits_for(layout_of(robot))
    for gait, gains in SHIPPED_FEEDBACK[robot].items():
        gaits[gait] = replace(gaits[gait], gains=gains)
    return gaits


@dataclass(frozen=True)
class DescribedRobot:
    """A robot described by a file rather than shipped (``gaitd tune --config``): its
    kind, the controller's layout and gait presets, its control rate [Hz] and the twin's
    body and actuators, all as the service builds them from the description."""

    kind: Robot
    layout: RobotLayout
    gaits: Mapping[str, GaitPreset]
    rate_hz: float
    body: Body | None = None
    actuator: Servo | Mapping[int, PdJoint] | None = None
    imu: ImuTiming | None = None  # its IMU's timing (calibration.sensing); None: the shipped


@dataclass(frozen=True)
class EpisodeResult:
    """What a batch of episodes did, sampled once per control tick.

    ``times`` (T,) [s] is the end of each tick; ``pitch``, ``roll``, ``yaw`` (batch, T)
    [rad] are the trunk's Z-Y-X attitude as the IMU reports it (pitch > 0 nose down, yaw
    wrapped to (−π, π]); ``x``, ``y`` (batch, T) [m] its position; ``forward_speed``
    (batch,) [m/s] the distance made good along the start heading (+x) over the whole
    episode; ``fell`` (batch,) whether the robot fell at any time.
    """

    times: FloatArray
    pitch: FloatArray
    roll: FloatArray
    yaw: FloatArray
    x: FloatArray
    y: FloatArray
    forward_speed: FloatArray
    fell: npt.NDArray[np.bool_]


def layout_of(robot: Robot) -> RobotLayout:
    """The shipped layout of ``robot``."""
    if robot == "hexapod":
        return hexapod_layout()
    if robot == "quadruped":
        return quadruped_layout()
    raise ValueError(f"unknown robot {robot!r}; known: hexapod, quadruped")


def twin_of(robot: Robot, layout: RobotLayout, terrain: str = "flat", seed: int = 0,
            relief: float | None = None, *, body: Body | None = None,
            actuator: Servo | Mapping[int, PdJoint] | None = None) -> TwinModel:
    """The twin of ``layout``: its legs, joint ranges and neutral poses; ``seed`` and
    ``relief`` [m] shape rough ground; ``body`` and ``actuator`` a description's (default
    the shipped robot's) (:func:`sim_stub.twin.model.build_twin`)."""
    index = {j.name: i for i, j in enumerate(layout.joints)}
    legs = []
    for leg in layout.legs:
        by_role = {j.role: (index[j.name], j) for j in layout.joints if j.leg == leg.name}
        roles = [r for r in ("thigh", "knee", "ankle") if r in by_role]
        if "knee" not in by_role:
            raise ValueError(f"leg {leg.name!r} needs a knee joint for the twin")
        legs.append(LegJoints(
            name=leg.name, side=leg.side, position=leg.position,
            thigh=by_role["thigh"][0], knee=by_role["knee"][0],
            ankle=by_role["ankle"][0] if "ankle" in by_role else None,
            neutral=tuple(by_role[r][1].neutral for r in roles),
            direction=tuple(by_role[r][1].direction for r in roles),
        ))
    limits = {i: (j.lower, j.upper) for i, j in enumerate(layout.joints)}
    return build_twin(robot, build_legs(robot, legs), limits, len(layout.joints),
                      body=body, actuator=actuator, terrain=terrain, seed=seed, relief=relief)


def run_episodes(robot: Robot | DescribedRobot, gait: str, gains: FeedbackGains | None,  # noqa: PLR0917
                 batch: int, duration: float, seed: int = 0, terrain: str = "flat",
                 feedback: bool = True,
                 controller: Literal["gdcpg", "matsuoka"] = "gdcpg", *,
                 payload: float = 0.0,
                 push: tuple[float, float] | None = None,
                 threads: int | None = None) -> EpisodeResult:
    """Run ``batch`` closed-loop episodes of ``duration`` [s] (module docstring) of a
    shipped robot, or of a :class:`DescribedRobot`."""
    described = robot if isinstance(robot, DescribedRobot) else None
    kind = robot.kind if isinstance(robot, DescribedRobot) else robot
    layout = described.layout if described is not None else layout_of(kind)
    if controller not in ("gdcpg", "matsuoka"):
        raise ValueError(f"unknown controller {controller!r}; known: gdcpg, matsuoka")
    if controller == "matsuoka" and gains is not None:
        raise ValueError("the Matsuoka baseline has no feedback gains; pass gains=None")
    if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
        raise ValueError(f"batch must be a positive integer, got {batch!r}")
    rate = described.rate_hz if described is not None else CONTROL_RATE_HZ[kind]
    ticks = round(duration * rate) if isinstance(duration, int | float) else 0
    if not ticks > 0:
        raise ValueError(f"duration must cover at least one control tick (1/{rate:g} s), "
                         f"got {duration!r}")
    gaits = dict(described.gaits) if described is not None else shipped_gaits(kind)
    loco: Locomotion | Matsuoka = (
        Matsuoka(layout, gaits, batch, gait=gait) if controller == "matsuoka"
        else Locomotion(layout, gaits, batch=batch, gains=gains, gait=gait))
    twin = (twin_of(kind, layout, terrain, seed) if described is None
            else twin_of(kind, layout, terrain, seed, body=described.body,
                         actuator=described.actuator))
    if payload:
        twin.model.body_mass[twin.model.body("trunk").id] += payload
    push_tick = -1 if push is None else round(push[0] * rate)
    sims = TwinBatch(twin, batch, threads)
    imu = described.imu if described is not None and described.imu is not None \
        else SHIPPED_IMU[kind]
    loop = SensedTwins(sims, imu, rate)
    command = GaitCommand(gait)
    dt = 1.0 / rate
    sims.reset(loco.stand_pose())
    loop.start()
    pitch, roll, yaw = (np.empty((batch, ticks)) for _ in range(3))
    x, y = np.empty((batch, ticks)), np.empty((batch, ticks))
    for k in range(ticks):
        if k == push_tick and push is not None:
            heading = sims.attitude[:, 2]
            left = np.stack([-np.sin(heading), np.cos(heading), np.zeros(batch)], axis=1)
            sims.push(left * push[1])
        targets = loco.step(dt, command, loop.attitude_seen if feedback else None)
        loop.tick(targets.position, targets.velocity)
        att, where = sims.attitude, sims.position
        roll[:, k], pitch[:, k], yaw[:, k] = att.T
        x[:, k], y[:, k] = where[:, 0], where[:, 1]
    times = np.arange(1, ticks + 1, dtype=np.float64) * dt
    return EpisodeResult(times, pitch, roll, yaw, x, y, x[:, -1] / times[-1], sims.fell)
