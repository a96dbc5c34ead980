"""The simulated world's true pose: its side channel, the hardware's pose source, /tf."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import RobotDescription
from firmware_host.hardware import Hardware, Pose
from firmware_host.recording.messages import quaternion
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.records import RecordLayout
from firmware_host.simulation import GroundTruth
from sim_stub.plant import BodyState
from sim_stub.pose import POSE, PosePublisher, PoseReceiver, TruePose, pose_channel


def _body(x: float, yaw: float = 0.0) -> BodyState:
    return BodyState(x, 0.5 * x, 0.3, 0.01, -0.02, yaw, 0.1, (True,) * 4)


def test_the_receiver_keeps_the_first_and_the_newest_pose() -> None:
    world, reader = pose_channel()
    publisher, receiver = PosePublisher(world), PoseReceiver(reader)
    try:
        assert receiver.latest() is None and receiver.first is None
        for k in range(5):
            publisher.publish(100.0 + k, _body(0.1 * k), fell=k == 4)
        latest = receiver.latest()
        assert latest == TruePose(104.0, 0.4, 0.2, 0.3, 0.01, -0.02, 0.0, True)
        assert receiver.first is not None and receiver.first.t == 100.0
        assert receiver.latest() == latest  # nothing new: the newest stays
    finally:
        publisher.close()
        receiver.close()


def test_a_reader_that_never_reads_never_blocks_the_world() -> None:
    world, reader = pose_channel()
    publisher, receiver = PosePublisher(world), PoseReceiver(reader)
    try:
        start = time.monotonic()
        for k in range(20_000):
            publisher.publish(float(k), _body(0.0), fell=False)
        assert time.monotonic() - start < 5.0
        assert publisher.dropped > 0  # the queue filled up and the rest was dropped
        first = receiver.latest()
        assert receiver.first is not None and receiver.first.t == 0.0
        assert first is not None and first.t == 20_000 - 1 - publisher.dropped
    finally:
        publisher.close()
        receiver.close()


def test_a_datagram_of_the_wrong_size_is_refused() -> None:
    with pytest.raises(ValueError, match=f"has {POSE.size} bytes, got 3"):
        TruePose.unpack(b"abc")


def test_ground_truth_reports_straight_line_distance_and_the_latched_fall() -> None:
    world, reader = pose_channel()
    publisher, truth = PosePublisher(world), GroundTruth(PoseReceiver(reader))
    try:
        assert truth.read() is None and truth.distance == 0.0 and not truth.fell
        publisher.publish(1.0, _body(0.2), fell=False)
        publisher.publish(2.0, _body(1.0), fell=False)
        assert truth.read() == Pose(1.0, 0.5, 0.3, 0.01, -0.02, 0.0)
        assert truth.distance == pytest.approx(math.hypot(0.8, 0.4))
        assert not truth.fell
        publisher.publish(3.0, _body(1.1), fell=True)
        assert truth.fell
    finally:
        publisher.close()
        truth.close()


class _FixedPose:
    def __init__(self, pose: Pose | None) -> None:
        self.pose = pose
        self.reads = 0

    def read(self) -> Pose | None:
        self.reads += 1
        return self.pose


class _NoJoints:
    """A bus carrying every joint of a description, with nothing on the wire."""

    def __init__(self, description: RobotDescription) -> None:
        self.name = "all"
        self.indices = np.arange(len(description.joints))
        self.joint_names = tuple(j.name for j in description.joints)
        self.positions = np.zeros(len(description.joints))

    def collect(self, now: float) -> None:
        pass


def test_hardware_reads_the_pose_at_collect_and_has_none_without_a_source() -> None:
    description = load_description(shipped_description_path("quadruped"))
    source = _FixedPose(Pose(1.0, 2.0, 0.5, 0.0, 0.1, 0.2))
    with_pose = Hardware(description, [_NoJoints(description)], None,  # type: ignore[list-item]
                         pose_source=source)
    assert with_pose.pose() is None  # nothing collected yet
    with_pose.collect(0.0)
    assert with_pose.pose() == source.pose and source.reads == 1
    without = Hardware(description, [_NoJoints(description)], None)  # type: ignore[list-item]
    without.collect(0.0)
    assert without.pose() is None


def _record(path: Path, poses: list[tuple[float, ...] | None]) -> list[dict[str, object]]:
    layout = RecordLayout("r1", ("a", "b"), ("L", "R"))
    rec = Recorder.start(path, layout, "", "test")
    for k, pose in enumerate(poses):
        rec.tick(k, 0.04 * k, dt=0.04, lateness_us=0.0, mode="walk", gait="trot",
                 target=[0.0, 0.0], measured=[0.0, 0.0], phase=[0.0, 0.0],
                 amplitude=[0.0, 0.0], offset=[0.0, 0.0], feed=[0.0, 0.0],
                 support=[True, False], duty=0.5, attitude=(0.05, -0.1, 0.3), stale=False,
                 command={}, pose=pose)  # type: ignore[arg-type]
    assert rec.close().error is None
    with path.open("rb") as stream:
        return [json.loads(m.data) for _s, _c, m in make_reader(stream).iter_messages(
            topics=["/tf"])]


def test_tf_carries_the_pose_when_there_is_one_and_the_attitude_alone_otherwise(
        tmp_path: Path) -> None:
    poses: list[tuple[float, ...] | None] = [(0.1 * k, -0.02 * k, 0.4, 0.0, 0.2, 0.1 * k)
                                             for k in range(3)]
    tf = _record(tmp_path / "sim.mcap", poses)
    assert [m["translation"] for m in tf] == [{"x": 0.1 * k, "y": -0.02 * k, "z": 0.4}
                                              for k in range(3)]
    assert [m["rotation"] for m in tf] == [quaternion(0.0, 0.2, 0.1 * k) for k in range(3)]
    robot = _record(tmp_path / "robot.mcap", [None, None])
    assert [m["translation"] for m in robot] == [{"x": 0.0, "y": 0.0, "z": 0.0}] * 2
    assert robot[0]["rotation"] == quaternion(0.05, -0.1, 0.3)  # the IMU's attitude


def test_a_pose_of_the_wrong_length_is_refused_and_nothing_is_sent(tmp_path: Path) -> None:
    layout = RecordLayout("r1", ("a", "b"), ("L", "R"))
    rec = Recorder.start(tmp_path / "bad.mcap", layout, "", "test")
    try:
        with pytest.raises(ValueError, match=r"pose must be \(x, y, z, roll, pitch, yaw\)"):
            rec.tick(0, 0.0, dt=0.04, lateness_us=0.0, mode="walk", gait="trot",
                     target=[0.0, 0.0], measured=[0.0, 0.0], phase=[0.0, 0.0],
                     amplitude=[0.0, 0.0], offset=[0.0, 0.0], feed=[0.0, 0.0],
                     support=[True, False], duty=0.5, attitude=None, stale=False, command={},
                     pose=(1.0, 2.0))  # type: ignore[arg-type]
    finally:
        summary = rec.close()
    assert summary.ticks_sent == 0 and summary.counts.get("/tf", 0) == 0
