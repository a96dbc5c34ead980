"""The live view's messages from Zenoh payloads: each sample once, the recording's schemas,
joint frames that place the feet where the body has them (issue 14).

Payloads are the ones the service publishes, built by :mod:`firmware_host.telemetry` from
a tick record; the view is the :class:`RobotView` that ``gaitd watch``'s feed fills.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

import jsonschema
import numpy as np
import pytest

from firmware_host.description.kinematics import BASE_LINK, build_chain, leg_geometries
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.link.operator import RobotView
from firmware_host.liveview.schemas import LIVE_CHANNELS
from firmware_host.liveview.translate import LiveTranslator
from firmware_host.recording.messages import joint_transforms
from sim_stub.plant import foot_position

NS = 1_700_000_000_123_456_789


@pytest.fixture(scope="module")
def description() -> Any:
    return load_description(shipped_description_path("hexapod"))


def joints(description: Any, tick: int, measured: list[float | None]) -> dict[str, Any]:
    names = [j.name for j in description.joints]
    return {"tick": tick, "t": tick * 0.02, "dt": 0.02, "lateness_us": 80.0 + tick,
            "name": names, "target": [0.1] * len(names), "measured": measured}


def imu(tick: int, roll: float = 0.1) -> dict[str, Any]:
    return {"tick": tick, "stale": False, "roll": roll, "pitch": -0.05, "yaw": 0.3}


def cpg(tick: int, support: list[bool]) -> dict[str, Any]:
    n = len(support)
    return {"tick": tick, "gait": "tripod", "leg": ["FL", "ML", "RL", "FR", "MR", "RR"][:n],
            "phase": [0.5] * n, "amplitude": [1.0] * n, "offset": [0.0] * n,
            "feed": [0.0] * n, "support": support, "duty": 0.5}


def valid(topic: str, message: dict[str, Any]) -> None:
    jsonschema.validate(json.loads(json.dumps(message)), LIVE_CHANNELS[topic])


def test_each_sample_becomes_its_messages_once_and_they_validate(description: Any) -> None:
    translator = LiveTranslator(build_chain(description))
    view = RobotView("hexapod")
    n = len(description.joints)
    view.telemetry["joints"] = joints(description, 10, [0.2] * n)
    view.telemetry["imu"] = imu(10)
    view.telemetry["cpg"] = cpg(10, [True, False, True, False, True, False])
    view.status = {"mode": "walk", "gait": "tripod", "speed": 1.0, "amplitude": 1.0,
                   "heading": 0.0, "faults": []}
    out = translator.take(view, NS)
    topics = Counter(topic for topic, _ in out)
    assert topics == {"/tf": n + 1, "/joint_states": 1, "/gait": 1, "/tick": 1, "/status": 1}
    for topic, message in out:
        valid(topic, message)
    assert translator.take(view, NS + 1) == []  # nothing new, nothing sent
    tick = next(m for t, m in out if t == "/tick")
    assert (tick["tick"], tick["lateness_us"], tick["mode"]) == (10, 90.0, "walk")
    assert tick["attitude"] == {"roll": 0.1, "pitch": -0.05, "yaw": 0.3, "stale": False}
    gait = next(m for t, m in out if t == "/gait")
    assert gait["lane"] == [0.8, 1.0, 2.8, 3.0, 4.8, 5.0]
    base = next(m for t, m in out if t == "/tf" and m["child_frame_id"] == BASE_LINK)
    assert base["parent_frame_id"] == "world"

    view.telemetry["cpg"] = cpg(11, [False] * 6)  # a new sample: only its own message
    assert [t for t, _ in translator.take(view, NS + 2)] == ["/gait"]


def test_base_link_follows_the_simulated_pose_once_there_is_one(description: Any) -> None:
    translator = LiveTranslator(build_chain(description))
    view = RobotView("hexapod")
    view.telemetry["imu"] = imu(1, roll=0.1)
    first = [m for t, m in translator.take(view, NS) if t == "/tf"]
    assert [f["translation"] for f in first] == [{"x": 0.0, "y": 0.0, "z": 0.0}]  # a robot
    view.telemetry["pose"] = {"tick": 2, "x": 0.5, "y": -0.1, "z": 0.12, "roll": 0.0,
                              "pitch": 0.0, "yaw": 0.2}
    view.telemetry["imu"] = imu(2, roll=0.1)
    posed = [m for t, m in translator.take(view, NS) if t == "/tf"]
    assert len(posed) == 1 and posed[0]["translation"] == {"x": 0.5, "y": -0.1, "z": 0.12}
    valid("/tf", posed[0])
    view.telemetry["imu"] = imu(3, roll=0.1)
    assert translator.take(view, NS) == []  # the IMU no longer moves base_link


def test_a_tick_waits_for_a_status_and_its_imu_and_cpg_samples(description: Any) -> None:
    translator = LiveTranslator(build_chain(description))
    view = RobotView("hexapod")
    n = len(description.joints)
    view.telemetry.update(joints=joints(description, 3, [0.0] * n), imu=imu(3),
                          cpg=cpg(3, [True] * 6))
    assert "/tick" not in [t for t, _ in translator.take(view, NS)]  # no status: no mode yet
    view.status = {"mode": "stand", "gait": "tripod", "faults": []}
    view.telemetry.update(imu=imu(4), cpg=cpg(4, [True] * 6))
    translator.take(view, NS)
    view.telemetry["joints"] = joints(description, 5, [0.0] * n)
    assert "/tick" not in [t for t, _ in translator.take(view, NS)]  # imu, cpg of tick 4
    view.telemetry.update(imu=imu(5, roll=-0.2), cpg=cpg(5, [False] * 6))
    ticks = [m for t, m in translator.take(view, NS) if t == "/tick"]
    assert len(ticks) == 1 and ticks[0]["tick"] == 5
    assert ticks[0]["attitude"]["roll"] == -0.2 and ticks[0]["legs"]["support"] == [False] * 6
    assert ticks[0]["mode"] == "stand"


def test_joint_frames_place_the_feet_where_the_body_has_them(description: Any) -> None:
    chain = build_chain(description)
    rng = np.random.default_rng(3)
    q = np.array([rng.uniform(j.lower, j.upper) for j in description.joints])
    frames = {m["child_frame_id"]: m for m in joint_transforms(NS, chain, q.tolist())}
    assert len(frames) == len(description.joints)
    for message in frames.values():
        jsonschema.validate(message, LIVE_CHANNELS["/tf"])

    def place(link: str) -> tuple[np.ndarray, np.ndarray]:
        """Compose the published frames (and the URDF's fixed foot joint) up to base_link."""
        if link == BASE_LINK:
            return np.eye(3), np.zeros(3)
        fixed = next((j for j in chain.joints if j.child == link and j.index is None), None)
        if fixed is not None:
            rotation, position = place(fixed.parent)
            return rotation @ fixed.turn, position + rotation @ np.array(fixed.origin)
        m = frames[link]
        x, y, z, w = (m["rotation"][k] for k in "xyzw")
        turn = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        offset = np.array([m["translation"][k] for k in "xyz"])
        rotation, position = place(m["parent_frame_id"])
        return rotation @ turn, position + rotation @ offset

    for leg in leg_geometries(description):
        np.testing.assert_allclose(place(f"{leg.name}_foot")[1], foot_position(leg, q),
                                   atol=1e-12, err_msg=leg.name)


def test_an_unmeasured_joint_is_drawn_at_its_last_measured_angle(description: Any) -> None:
    chain = build_chain(description)
    translator = LiveTranslator(chain)
    view = RobotView("hexapod")
    n = len(description.joints)
    view.telemetry["joints"] = joints(description, 1, [None] * n)  # never measured: target
    first = {m["child_frame_id"]: m for t, m in translator.take(view, NS) if t == "/tf"}
    view.telemetry["joints"] = joints(description, 2, [0.3] * n)
    translator.take(view, NS)
    view.telemetry["joints"] = joints(description, 3, [None] * n)  # silent: the last one
    third = {m["child_frame_id"]: m for t, m in translator.take(view, NS) if t == "/tf"}
    at_target = {m["child_frame_id"]: m for m in joint_transforms(NS, chain, [0.1] * n)}
    at_last = {m["child_frame_id"]: m for m in joint_transforms(NS, chain, [0.3] * n)}
    assert first == at_target and third == at_last


def test_joints_of_another_robot_get_no_frames_and_one_warning(description: Any) -> None:
    translator = LiveTranslator(build_chain(description))
    view = RobotView("hexapod")
    warnings = []
    for tick in (1, 2):
        view.telemetry["joints"] = {"tick": tick, "name": ["a", "b"], "target": [0.0, 0.0],
                                    "measured": [0.0, 0.0]}
        out = translator.take(view, NS)
        assert "/tf" not in [t for t, _ in out]
        assert "/joint_states" in [t for t, _ in out]
        warnings += [m["message"] for t, m in out if t == "/log"]
    assert len(warnings) == 1 and "not the description's" in warnings[0]


def test_robot_log_and_liveliness_arrive_on_log_once(description: Any) -> None:
    translator = LiveTranslator(build_chain(description))
    view = RobotView("hexapod")
    view.events.append(("alive", 0.0))
    view.log.append({"level": "warning", "message": "FL_knee hot", "time": 1_700_000_000.5})
    out = translator.take(view, NS)
    logs = [m for t, m in out if t == "/log"]
    assert [m["message"] for m in logs] == ["robot 'hexapod' is alive", "FL_knee hot"]
    assert logs[1]["level"] == 3 and logs[1]["timestamp"] == {"sec": 1_700_000_000,
                                                              "nsec": 500_000_000}
    for message in logs:
        valid("/log", message)
    view.events.append(("gone", 1.0))
    view.log.append({"level": "info", "message": "standing", "time": 1_700_000_001.0})
    again = [m["message"] for t, m in translator.take(view, NS) if t == "/log"]
    assert again == ["robot 'hexapod' went away; waiting for it to come back", "standing"]
    assert translator.take(view, NS) == []
