"""The locomotion pipeline: commands, stop, transitions, determinism, replay, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from ctrl_helpers import period_of, run

from controllers.gaits import HEXAPOD_GAITS, QUADRUPED_GAITS, gaits_for
from controllers.layout import RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import Attitude, FeedbackGains, GaitCommand, Locomotion

HEX, QUAD = hexapod_layout(), quadruped_layout()


def _script(n: int, seed: int) -> list[tuple[float, GaitCommand, Attitude | None]]:
    """A varied, jittered tick sequence: gait changes, speed, amplitude, stop, IMU gaps."""
    rng = np.random.default_rng(seed)
    gaits = ["tripod", "tetrapod", "wave"]
    out: list[tuple[float, GaitCommand, Attitude | None]] = []
    command = GaitCommand("tripod")
    for k in range(n):
        if k % 60 == 0:
            command = GaitCommand(str(rng.choice(gaits)), speed=float(rng.uniform(0.5, 1.5)),
                              amplitude=float(rng.uniform(0.5, 1.2)),
                              heading=float(rng.uniform(-1, 1)), walking=bool(k % 180))
        attitude = None if k % 45 < 5 else Attitude(*rng.uniform(-0.2, 0.2, 3).tolist())
        out.append((0.02 + float(rng.normal(0.0, 5e-5)), command, attitude))
    return out


def _play(loco: Locomotion, script: list[tuple[float, GaitCommand, Attitude | None]]
          ) -> list[np.ndarray]:
    return [np.concatenate([o.position, o.velocity], axis=1)
            for o in (loco.step(dt, c, a) for dt, c, a in script)]


def test_same_inputs_give_bit_identical_outputs() -> None:
    script = _script(400, 1)
    one = _play(Locomotion(HEX, gaits_for(HEX)), script)
    two = _play(Locomotion(HEX, gaits_for(HEX)), script)
    assert all(np.array_equal(a, b) for a, b in zip(one, two, strict=True))


def test_snapshot_and_restore_replay_bit_exactly() -> None:
    script = _script(500, 2)
    loco = Locomotion(HEX, gaits_for(HEX))
    _play(loco, script[:230])
    snap = loco.snapshot()
    original = _play(loco, script[230:])
    fresh = Locomotion(HEX, gaits_for(HEX))
    _play(fresh, _script(50, 9))  # some unrelated history first
    fresh.restore(snap)
    assert all(np.array_equal(a, b) for a, b in
               zip(original, _play(fresh, script[230:]), strict=True))


def test_restore_refuses_a_foreign_snapshot() -> None:
    snap = Locomotion(QUAD, gaits_for(QUAD)).snapshot()
    with pytest.raises(ValueError, match="does not fit"):
        Locomotion(HEX, gaits_for(HEX)).restore(snap)


def test_unknown_gait_is_refused_and_nothing_changes() -> None:
    loco, twin = Locomotion(HEX, gaits_for(HEX)), Locomotion(HEX, gaits_for(HEX))
    for robot in (loco, twin):
        robot.step(0.02, GaitCommand("wave"), None)
    with pytest.raises(ValueError, match="unknown gait 'moonwalk'; known gaits: tripod, "
                                         "tetrapod, wave"):
        loco.step(0.02, GaitCommand("moonwalk"), None)
    with pytest.raises(ValueError, match="unknown gait"):
        loco.check_gait("moonwalk")
    a, b = loco.step(0.02, GaitCommand("wave"), None), twin.step(0.02, GaitCommand("wave"), None)
    assert np.array_equal(a.position, b.position) and loco.gait == "wave"


@pytest.mark.parametrize("dt", [math.nan, math.inf, -0.02, None])
def test_bad_dt_is_refused_and_nothing_changes(dt: object) -> None:
    loco, twin = Locomotion(HEX, gaits_for(HEX)), Locomotion(HEX, gaits_for(HEX))
    with pytest.raises(ValueError, match="dt must be"):
        loco.step(dt, GaitCommand("tripod"), None)  # type: ignore[arg-type]
    command = GaitCommand("tripod")
    a, b = loco.step(0.02, command, None), twin.step(0.02, command, None)
    assert np.array_equal(a.position, b.position)


@pytest.mark.parametrize("kwargs, match", [
    ({"speed": math.nan}, "speed must be a finite number"),
    ({"speed": 0.0}, "speed must be in"),
    ({"amplitude": 2.5}, "amplitude must be in"),
    ({"heading": math.inf}, "heading must be a finite number"),
    ({"walking": 1}, "walking must be a bool"),
    ({"gait": ""}, "gait must be a non-empty string"),
])
def test_bad_commands_are_refused(kwargs: dict[str, object], match: str) -> None:
    values: dict[str, object] = {"gait": "tripod"} | kwargs
    with pytest.raises(ValueError, match=match):
        GaitCommand(**values)  # type: ignore[arg-type]


def test_not_a_command_is_refused() -> None:
    with pytest.raises(ValueError, match="command must be a GaitCommand"):
        Locomotion(HEX, gaits_for(HEX)).step(0.02, "tripod", None)  # type: ignore[arg-type]


def test_starts_standing_then_walks_and_stops_smoothly_into_the_stand_pose() -> None:
    loco = Locomotion(QUAD, gaits_for(QUAD), gait="walk")
    stand = loco.stand_pose()
    assert loco.is_stopped and np.array_equal(stand, QUAD.joint_array("neutral"))
    first = loco.step(0.004, GaitCommand("walk", walking=False), None)
    assert np.array_equal(first.position[0], stand)
    result = run(QUAD, [(4.0, GaitCommand("walk")), (3.0, GaitCommand("walk", walking=False))],
                 0.004, loco=loco)
    assert not np.allclose(result.position[1000], stand)  # it walked
    assert np.abs(np.diff(result.position, axis=0)).max() < 8.0 * 0.004  # never jumped
    assert np.abs(result.position[-1] - stand).max() < 1e-4
    assert loco.is_stopped and loco.support.all()
    hips = [j for j, joint in enumerate(QUAD.joints) if joint.role == "hip"]
    assert np.all(result.position[:, hips] == 0.0)  # held at neutral throughout


def test_velocity_is_the_derivative_of_the_position() -> None:
    dt = 0.0005
    result = run(HEX, [(1.0, GaitCommand("tripod")), (1.0, GaitCommand("wave", speed=1.3))], dt)
    numeric = (result.position[2:] - result.position[:-2]) / (2 * dt)
    assert np.abs(numeric - result.velocity[1:-1]).max() < 0.02


def test_speed_scales_the_frequency_and_amplitude_the_swing() -> None:
    preset = HEXAPOD_GAITS["tripod"]
    for speed in (0.5, 2.0):
        command = GaitCommand("tripod", speed=speed)
        result = run(HEX, [(1.0 + 3 * period_of(preset, speed), command)], 0.002)
        _, rate = result.signal("thigh")
        rising = np.nonzero((rate[:-1, 0] < 0) & (rate[1:, 0] >= 0))[0]
        measured = np.diff(rising[-3:]).mean() * 0.002
        assert measured == pytest.approx(period_of(preset, speed), rel=0.01)
    half = run(HEX, [(3.0, GaitCommand("tripod", amplitude=0.5))], 0.002).signal("thigh")[0]
    assert np.abs(half[-500:]).max() == pytest.approx(0.5 * preset.thigh * 0.05, rel=1e-3)


TRANSITIONS = [(QUAD, ["walk", "trot", "gallop", "walk"]),
               (HEX, ["tripod", "tetrapod", "wave", "tripod", "wave", "tetrapod"])]


@pytest.mark.parametrize("layout, sequence", TRANSITIONS, ids=["quadruped", "hexapod"])
def test_gait_transitions_stay_within_servo_speed_and_relock(layout: RobotLayout,
                                                             sequence: list[str]) -> None:
    dt, dwell = 0.01, 4.0
    gaits = gaits_for(layout)
    result = run(layout, [(dwell, GaitCommand(g)) for g in sequence], dt)
    step = np.abs(np.diff(result.position, axis=0))
    assert np.all(step <= layout.joint_array("max_speed") * dt)  # one tick of servo slew
    ticks = round(dwell / dt)
    for k, name in enumerate(sequence[1:], start=1):
        lags = np.array([gaits[name].lag(leg) for leg in layout.leg_names])
        phase = result.phase[k * ticks:(k + 1) * ticks]
        error = np.abs(np.angle(np.exp(1j * ((phase[:, :1] - phase) - (lags - lags[0])))))
        unlocked = np.nonzero(error.max(axis=1) > 0.05)[0]
        relock = (unlocked[-1] + 1) * dt if len(unlocked) else 0.0
        assert relock <= 2.5, f"{name}: phases re-locked after {relock:.2f} s"


def test_population_rows_share_the_command_but_not_the_gains() -> None:
    gains = FeedbackGains(np.linspace(0, 1, 30), np.zeros(30), np.zeros(30))
    loco = Locomotion(QUAD, gaits_for(QUAD), batch=30, gains=gains)
    out = loco.step(0.004, GaitCommand("trot"), Attitude(0.0, 0.1, 0.0))
    assert out.position.shape == out.velocity.shape == (30, 12)
    thighs = out.position[:, QUAD.joint_names.index("FL_thigh")]
    assert np.all(np.diff(thighs) < 0)  # more gain, more (negative) front correction
    assert loco.phase.shape == loco.amplitude.shape == loco.offset.shape == (30, 4)
    assert loco.support.shape == (30, 4) and loco.duty == 0.5


@pytest.mark.parametrize("per_row_gains", [True, False])
def test_per_row_attitudes_give_each_row_its_own_feedback(per_row_gains: bool) -> None:
    """A (batch, 3) attitude does for each row what that row's own Attitude would."""
    rows = np.array([[0.05, -0.1, 0.2], [-0.02, 0.08, -3.1], [0.0, 0.0, 3.0]])
    kp, kr, ky = np.array([0.2, 0.6, 1.0]), np.full(3, 0.4), np.array([0.3, 0.1, 0.5])
    gains = FeedbackGains(kp, kr, ky) if per_row_gains else None
    batched = Locomotion(QUAD, gaits_for(QUAD), batch=3, gains=gains)
    singles = [Locomotion(QUAD, gaits_for(QUAD),
                          gains=FeedbackGains(kp[i], kr[i], ky[i]) if per_row_gains else None)
               for i in range(3)]
    command = GaitCommand("trot", heading=0.3)  # row 1's yaw error wraps past −π
    for _ in range(5):
        out = batched.step(0.004, command, rows)
        for i, loco in enumerate(singles):
            one = loco.step(0.004, command, Attitude(*rows[i].tolist()))
            np.testing.assert_allclose(out.position[i], one.position[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(batched.feed[i], loco.feed[0], rtol=0, atol=1e-12)
    assert np.ptp(batched.feed[:, 0]) > 0.01  # the rows really differ


@pytest.mark.parametrize("attitude", [np.zeros((2, 3)), np.zeros(3), np.full((3, 3), np.nan),
                                      "level"])
def test_bad_per_row_attitude_is_refused_and_nothing_changes(attitude: object) -> None:
    loco = Locomotion(QUAD, gaits_for(QUAD), batch=3)
    loco.step(0.004, GaitCommand("walk"), None)
    before = loco.snapshot()
    with pytest.raises(ValueError, match=r"finite \(3, 3\) array"):
        loco.step(0.004, GaitCommand("trot"), attitude)  # type: ignore[arg-type]
    after = loco.snapshot()
    assert after.gait == before.gait and after.command == before.command
    np.testing.assert_array_equal(after.cpg.state, before.cpg.state)


def test_presets_must_cover_the_layouts_legs() -> None:
    wrong = {"tripod": HEXAPOD_GAITS["tripod"]}
    with pytest.raises(ValueError, match="covers legs"):
        Locomotion(QUAD, wrong)
    with pytest.raises(ValueError, match="unknown gait"):
        Locomotion(QUAD, gaits_for(QUAD), gait="tripod")
    with pytest.raises(ValueError, match="at least one preset"):
        Locomotion(QUAD, {})


def test_offsets_move_the_stand_pose() -> None:
    shifted = {"walk": replace(QUADRUPED_GAITS["walk"], offset=2.0)}
    loco = Locomotion(QUAD, shifted)
    thigh = QUAD.joint_names.index("FL_thigh")
    assert loco.stand_pose()[thigh] == pytest.approx(1.2 + 2.0 * 0.0952)
