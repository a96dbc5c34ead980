"""A real recording of each robot, read back with the ``mcap`` reader (issue 7 "Tests")."""

from __future__ import annotations

import json
import math

import jsonschema
import numpy as np
import pytest
from conftest import TICKS, Recorded
from mcap.reader import make_reader
from recording_driver import ROBOTS, SOFTWARE

from firmware_host.recording.messages import quaternion
from firmware_host.recording.reader import read_recording
from firmware_host.recording.schemas import CHANNELS

FOXGLOVE_NAMES = {"/log": "foxglove.Log", "/tf": "foxglove.FrameTransform",
                  "/tick": "gaitd.Tick", "/command": "gaitd.Command", "/status": "gaitd.Status"}


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_message_is_valid_against_its_schema(recorded: dict[str, Recorded],
                                                   robot: str) -> None:
    with recorded[robot].path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert names == FOXGLOVE_NAMES  # exact: Foxglove matches on the name
        validators = {}
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
            document = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(document)
            validators[channel.topic] = jsonschema.Draft202012Validator(document)
        seen: dict[str, int] = {}
        for _schema, channel, message in reader.iter_messages():
            validators[channel.topic].validate(json.loads(message.data))
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert set(seen) == set(CHANNELS)
    assert seen["/tick"] == TICKS
    assert seen["/tf"] == recorded[robot].loop.frame_count(TICKS)  # 50 Hz at most
    assert seen["/command"] == 2 and seen["/status"] == len(range(0, TICKS, 50))


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_file_holds_exactly_what_the_loop_fed(recorded: dict[str, Recorded],
                                                  robot: str) -> None:
    rec = recorded[robot]
    assert rec.summary.error is None and rec.summary.dropped == 0 and rec.summary.lost == 0
    assert rec.summary.ticks_recorded == rec.summary.ticks_sent == TICKS
    assert rec.summary.files == (str(rec.path),)
    got = read_recording(rec.path)
    assert (got.robot_id, got.software_version, got.layout) == (
        rec.layout.robot_id, SOFTWARE, rec.layout)
    assert got.description_toml == rec.toml  # replay rebuilds the controller from this
    assert got.start_time.endswith("Z") and got.start_time_ns > 1.6e18
    ticks = got.ticks
    assert ticks.tick.tolist() == list(range(TICKS))
    for k in (0, 1, 20, 50, 96, 150, 200, TICKS - 1):
        fed = rec.loop.tick_values(k)
        assert ticks.t[k] == fed["t"] and ticks.dt[k] == fed["dt"]
        assert ticks.lateness_us[k] == fed["lateness_us"]
        assert (ticks.mode[k], ticks.gait[k]) == (fed["mode"], fed["gait"])
        assert ticks.command[k] == fed["command"]
        np.testing.assert_array_equal(ticks.target[k], fed["target"])  # bit exact
        np.testing.assert_array_equal(ticks.measured[k], fed["measured"])  # NaN where NaN
        for name in ("phase", "amplitude", "offset", "feed", "support"):
            np.testing.assert_array_equal(getattr(ticks, name)[k], fed[name], err_msg=name)
        if fed["attitude"] is None:
            assert not ticks.has_attitude[k] and np.isnan(ticks.attitude[k]).all()
        else:
            assert ticks.has_attitude[k] and tuple(ticks.attitude[k]) == fed["attitude"]
        assert ticks.stale[k] == fed["stale"] and ticks.duty[k] == fed["duty"]
    assert [(c.verb, c.reply["ok"]) for c in got.commands] == [("walk", True), ("gait", False)]
    assert got.commands[1].args == {"gait": "bogus"} and got.commands[1].t == 150 / 500
    assert got.statuses[0].status == {"mode": "walk", "tick": 0, "faults": []}
    assert any(log.level == 4 and "over temperature" in log.message for log in got.logs)


def test_tf_is_the_attitude_as_a_unit_quaternion(recorded: dict[str, Recorded]) -> None:
    rec = recorded["hexapod"]
    with rec.path.open("rb") as stream:
        message = next(m for _s, _c, m in make_reader(stream).iter_messages(topics=["/tf"])
                       if json.loads(m.data)["child_frame_id"] == "base_link")  # not a joint
    tf = json.loads(message.data)
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "base_link")
    roll, pitch, yaw = rec.loop.tick_values(1)["attitude"]
    q = tf["rotation"]
    assert math.isclose(sum(v * v for v in q.values()), 1.0, rel_tol=1e-12)
    _assert_rotation(q, roll, pitch, yaw)
    stamp = tf["timestamp"]
    assert stamp["sec"] * 10**9 + stamp["nsec"] == message.log_time
    with rec.path.open("rb") as stream:
        times = [m.log_time for _s, _c, m in make_reader(stream).iter_messages(topics=["/tf"])
                 if json.loads(m.data)["child_frame_id"] == "base_link"]
    assert min(np.diff(times)) >= 20_000_000  # /tf at 50 Hz at most; /tick has them all


@pytest.mark.parametrize("roll,pitch,yaw", [(0.3, -0.7, 2.0), (-2.5, 1.2, -0.4), (0, 0, 0)])
def test_quaternion_turns_yaw_then_pitch_then_roll(roll: float, pitch: float,
                                                   yaw: float) -> None:
    _assert_rotation(quaternion(roll, pitch, yaw), roll, pitch, yaw)


def _assert_rotation(q: dict[str, float], roll: float, pitch: float, yaw: float) -> None:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    from_q = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    np.testing.assert_allclose(from_q, rz @ ry @ rx, atol=1e-12)


def test_log_times_follow_loop_time(recorded: dict[str, Recorded]) -> None:
    rec = recorded["quadruped"]
    start = read_recording(rec.path).start_time_ns
    with rec.path.open("rb") as stream:
        for _s, _c, message in make_reader(stream).iter_messages(topics=["/tick"]):
            body = json.loads(message.data)
            assert message.log_time == start + round(body["t"] * 1e9)
