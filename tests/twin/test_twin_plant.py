"""TwinPlant, the twin behind the simulation's Plant interface: stands, keeps time, refuses."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.episode import layout_of, twin_of
from sim_stub.plant import Plant
from sim_stub.twin.model import TIMESTEP
from sim_stub.twin.plant import TwinPlant


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
@pytest.mark.parametrize("terrain", ["flat", "rough"])
def test_it_stands_level_in_the_neutral_pose(robot: str, terrain: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    twin = twin_of(robot, layout, terrain=terrain, seed=11)  # type: ignore[arg-type]
    twin_plant = TwinPlant(twin)
    plant: Plant = twin_plant  # it is the simulation's Plant
    q = layout.joint_array("neutral")
    for _ in range(200):
        state = plant.step(0.01, q)
    assert sum(state.support) >= (len(twin.legs) if terrain == "flat" else 3)
    assert abs(state.roll) < 0.05 and abs(state.pitch) < 0.05
    assert abs(state.forward_speed) < 0.01
    assert state.z - float(twin.ground.height(state.x, state.y)) > 0.9 * twin.stand_height
    assert not twin_plant.fell


def test_physics_time_follows_the_callers_time_in_whole_steps() -> None:
    layout = layout_of("hexapod")
    plant = TwinPlant(twin_of("hexapod", layout))
    q = layout.joint_array("neutral")
    elapsed = 0.0
    rng = np.random.default_rng(2)
    for dt in rng.uniform(0.0, 0.013, 300):
        plant.step(float(dt), q)
        elapsed += float(dt)
        assert elapsed - TIMESTEP < plant.time <= elapsed + 1e-9


@pytest.mark.parametrize(("robot", "knee", "leg"), [("hexapod", 0.3, "ML"),
                                                    ("quadruped", -2.3, "FL")])
def test_joints_follow_their_targets(robot: str, knee: float, leg: str) -> None:
    layout = layout_of(robot)  # type: ignore[arg-type]
    plant = TwinPlant(twin_of(robot, layout))  # type: ignore[arg-type]
    q = layout.joint_array("neutral")
    plant.step(0.01, q)
    lifted = q.copy()
    lifted[layout.joint_names.index(f"{leg}_knee")] = knee  # knee signal +0.3: lift the leg
    for _ in range(100):
        state = plant.step(0.01, lifted)
    assert plant.joint_positions[layout.joint_names.index(f"{leg}_knee")] == pytest.approx(
        knee, abs=0.05)
    if robot == "hexapod":  # five legs still stand; a quadruped tips onto the lifted leg
        assert state.support[layout.leg_index(leg)] is False
        assert sum(state.support) == 5


def test_the_first_step_sets_the_robot_down_in_the_pose_it_is_handed() -> None:
    layout = layout_of("hexapod")
    twin = twin_of("hexapod", layout)
    folded = 0.3 * layout.joint_array("lower")  # as gaitd sim powers up
    plant = TwinPlant(twin)
    state = plant.step(0.0, folded)
    np.testing.assert_allclose(plant.joint_positions, folded, atol=1e-12)
    assert 0.0 < state.z < twin.stand_height


@pytest.mark.parametrize(("dt", "q", "match"), [
    (float("nan"), np.zeros(18), "dt must be"),
    (-0.01, np.zeros(18), "dt must be"),
    (0.01, np.zeros(17), "18 finite angles"),
    (0.01, np.full(18, np.inf), "18 finite angles"),
])
def test_bad_steps_are_refused_and_nothing_changes(dt: float, q: np.ndarray, match: str) -> None:
    layout = layout_of("hexapod")
    plant = TwinPlant(twin_of("hexapod", layout))
    plant.step(0.1, layout.joint_array("neutral"))
    before, time = plant.state, plant.time
    with pytest.raises(ValueError, match=match):
        plant.step(dt, q)
    assert plant.state == before and plant.time == time
