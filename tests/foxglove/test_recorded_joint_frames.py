"""A recording's ``/tf`` moves the legs as the live view does: a frame per joint at the last
measured angle, by the same function (issue 14). A real recorder process writes a real
MCAP file; the frames read back from it place the feet where the body had them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from firmware_host.description.kinematics import build_chain
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.recording.messages import joint_transforms
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.records import RecordLayout

RATE_HZ = 100.0
TICKS = 30  # 0.3 s: a joint-frame write every 2 ticks (20 ms)


def angles(k: int, n: int) -> np.ndarray:
    return 0.1 * np.sin(0.3 * k + np.arange(n))


def record(path: Path, toml: str, layout: RecordLayout) -> None:
    n, legs = len(layout.joint_names), len(layout.leg_names)
    rec = Recorder.start(path, layout, toml, "test")
    for k in range(TICKS):
        measured = angles(k, n)
        if k == 4:
            measured[0] = math.nan  # not measured this tick: drawn at the last measurement
        rec.tick(k, k / RATE_HZ, dt=1 / RATE_HZ, lateness_us=50.0, mode="walk", gait="tripod",
                 target=angles(k, n) + 0.5, measured=measured, phase=np.zeros(legs),
                 amplitude=np.ones(legs), offset=np.zeros(legs), feed=np.zeros(legs),
                 support=np.ones(legs, dtype=bool), duty=0.5, attitude=(0.0, 0.0, 0.0),
                 stale=False, command={})
    summary = rec.close()
    assert summary.error is None and summary.ticks_recorded == TICKS


def frames_by_time(path: Path) -> dict[int, dict[str, dict[str, object]]]:
    out: dict[int, dict[str, dict[str, object]]] = {}
    with path.open("rb") as stream:
        for _s, _c, message in make_reader(stream).iter_messages(topics=["/tf"]):
            body = json.loads(message.data)
            out.setdefault(message.log_time, {})[body["child_frame_id"]] = body
    return out


def test_the_recording_has_a_frame_per_joint_at_the_measured_angles(tmp_path: Path) -> None:
    source = shipped_description_path("hexapod")
    description = load_description(source)
    layout = RecordLayout(description.robot_id, tuple(j.name for j in description.joints),
                          tuple(leg.name for leg in description.legs))
    path = tmp_path / "walk.mcap"
    record(path, source.read_text(), layout)
    chain = build_chain(description)
    by_time = frames_by_time(path)
    start = min(by_time)
    written = 0
    for ns, frames in sorted(by_time.items()):
        k = round((ns - start) * RATE_HZ / 1e9)
        joints = {c: f for c, f in frames.items() if c != "base_link"}
        assert len(joints) == len(description.joints), k
        expected = angles(k, len(description.joints))
        if k == 4:
            expected[0] = angles(2, len(description.joints))[0]  # the last written measurement
        want = {m["child_frame_id"]: m for m in joint_transforms(ns, chain, expected.tolist())}
        assert joints == want, k
        written += 1
    assert written == TICKS // 2  # every 20 ms


def test_a_recording_without_a_description_has_no_joint_frames(tmp_path: Path) -> None:
    layout = RecordLayout("hexapod", ("a", "b"), ("L",))
    path = tmp_path / "bare.mcap"
    record(path, "", layout)
    children = {c for frames in frames_by_time(path).values() for c in frames}
    assert children == {"base_link"}
