"""``gaitd foxglove`` next to a running ``gaitd sim``, seen by two Foxglove viewers (issue 14).

Real processes on loopback: the simulated hexapod walks and publishes on Zenoh (scouting
off, 127.0.0.1), ``gaitd foxglove`` serves it on a free port of 127.0.0.1, and two test
viewers speak the Foxglove WebSocket protocol to it (:mod:`fgclient`). They check what
the Foxglove app relies on: the advertised channels and schemas, live messages at the
telemetry rates that validate against their schemas, a URDF the 3D panel can draw whose
links are the ``/tf`` frames, joints that move and a body that walks through the world as
the simulated one does; then the robot restarts and the view follows it without a
reconnect.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import ExitStack
from itertools import pairwise
from pathlib import Path

import jsonschema
import pytest
from fgclient import Received, Viewer, dial
from loopback import free_endpoint

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.urdf import urdf_xml
from firmware_host.link.config import DEFAULT_TELEMETRY_HZ
from firmware_host.liveview.schemas import LIVE_CHANNELS

pytestmark = pytest.mark.slow  # end-to-end: a walking simulator, a restart

WINDOW_S = 4.0
STREAM_HZ = DEFAULT_TELEMETRY_HZ["joints"]  # joints, imu and cpg: the shipped rate
TOLERANT = "silent_seconds_to_estop = 20.0"  # a CPU-starved simulator rides it out


def gaitd(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "firmware_host.cli", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(proc: subprocess.Popen[str], pattern: str, timeout: float) -> re.Match[str]:
    """The first stderr line of ``proc`` matching ``pattern``, within ``timeout`` s."""
    assert proc.stderr is not None
    seen: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        seen.append(line)
        if (found := re.search(pattern, line)) is not None:
            return found
        if not line and proc.poll() is not None:
            break
    pytest.fail(f"no {pattern!r} from {proc.args}:\n" + "".join(seen))


def stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=40)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out + err


@pytest.fixture
def config(tmp_path: Path) -> Path:
    text = shipped_description_path("hexapod").read_text()
    path = tmp_path / "hexapod.toml"
    path.write_text(re.sub(r"(?m)^silent_seconds_to_estop = .*$", TOLERANT, text))
    assert TOLERANT in path.read_text()
    return path


class Rig:
    """The simulator, the live view and its URL; the simulator can be restarted."""

    def __init__(self, config: Path) -> None:
        self.config = config
        self.endpoint = free_endpoint()
        self.sim = self.start_sim()
        wait_for(self.sim, "mode stand -> walk", 90)
        self.view = gaitd("foxglove", "--connect", self.endpoint, "--port", "0",
                          "--timeout", "10")
        found = wait_for(self.view, r"robot 'hexapod' on (ws://[\d.]+:\d+)", 30)
        self.url = found.group(1)

    def start_sim(self) -> subprocess.Popen[str]:
        return gaitd("sim", "--config", str(self.config), "--duration", "300",
                     "--listen", self.endpoint)


@pytest.fixture
def rig(config: Path) -> Iterator[Rig]:
    rig = Rig(config)
    try:
        yield rig
    finally:
        ends = [stop(rig.view), stop(rig.sim)]
        assert ends[0][0] == 0, ends[0][1]


@pytest.fixture
def viewers(rig: Rig) -> Iterator[list[Viewer]]:
    with ExitStack() as stack:
        opened = [Viewer(stack.enter_context(dial(rig.url))) for _ in range(2)]
        for viewer in opened:
            stack.callback(viewer.close)
        yield opened


def rate(received: Received, topic: str) -> float:
    """Messages per second over the span they arrived in."""
    times = [t for t, _, _ in received.messages.get(topic, [])]
    assert len(times) > 2, f"{topic}: {len(times)} messages"
    return (len(times) - 1) / (times[-1] - times[0])


def test_two_viewers_see_the_walking_robot_live_and_through_a_restart(
    rig: Rig, viewers: list[Viewer]
) -> None:
    assert rig.url.startswith("ws://127.0.0.1:")
    for viewer in viewers:
        channels = viewer.advertised(LIVE_CHANNELS)
        assert set(channels) == set(LIVE_CHANNELS)
        for topic, channel in channels.items():
            assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
            assert channel["schemaName"] == LIVE_CHANNELS[topic]["title"]
            assert json.loads(channel["schema"]) == LIVE_CHANNELS[topic]
        viewer.subscribe_all()
    time.sleep(WINDOW_S)
    got = [viewer.collect(0.0) for viewer in viewers]  # both read all along

    rates = {topic: rate(got[0], topic) for topic in ("/tick", "/joint_states", "/gait")}
    print("live rates [Hz]:", {t: round(r, 2) for t, r in rates.items()},
          "/tf", round(rate(got[0], "/tf"), 1))
    for topic, hz in rates.items():
        assert 0.8 * STREAM_HZ <= hz <= 1.2 * STREAM_HZ, (topic, hz)
    validators = {t: jsonschema.Draft202012Validator(s) for t, s in LIVE_CHANNELS.items()}
    for received in got:
        for topic, messages in received.messages.items():
            for _, _, message in messages:
                validators[topic].validate(message)
        ticks = [m["tick"] for m in received.of("/tick")]
        assert ticks == sorted(set(ticks)), "each tick once, in order"
        assert {m["mode"] for m in received.of("/tick")} == {"walk"}
        times = [m["t"] for m in received.of("/tick")]  # the robot's own timing, per tick
        assert all(b > a for a, b in pairwise(times)) and times[0] > 0
        assert all(m["dt"] > 0 and m["lateness_us"] != 0 for m in received.of("/tick"))
        assert len(received.of("/status")) >= 1 and len(received.of("/robot_description")) >= 1

    description = load_description(shipped_description_path("hexapod"))
    urdf = got[0].of("/robot_description")[-1]["data"]
    assert urdf == urdf_xml(description)
    links = {link.get("name") for link in ET.fromstring(urdf).iter("link")}
    frames = got[0].of("/tf")
    assert {f["child_frame_id"] for f in frames} == links - {
        f"{leg.name}_foot" for leg in description.legs}  # the feet are fixed in the URDF
    assert {f["parent_frame_id"] for f in frames} <= links | {"world"}
    coxa = [f["rotation"]["z"] for f in frames if f["child_frame_id"] == "FL_coxa_link"]
    assert max(coxa) - min(coxa) > 0.05, "the walking thigh turns its coxa"
    body = [f["translation"] for f in frames if f["child_frame_id"] == "base_link"]
    assert len(body) > 0.8 * STREAM_HZ * WINDOW_S  # the pose stream, at its rate
    assert body[-1]["x"] - body[0]["x"] > 0.05, "the simulated body walks forward in world"
    assert min(b["z"] for b in body) > 0.05, "at the simulated trunk's height, not zero"

    last_tick = got[0].of("/tick")[-1]["tick"]
    code, printed = stop(rig.sim)
    assert code == 0, printed
    gone = viewers[0].collect(2.0).of("/log")
    assert any("went away" in m["message"] for m in gone), gone
    assert rig.view.poll() is None, "the live view outlived the robot"

    rig.sim = rig.start_sim()
    deadline = time.monotonic() + 60
    fresh: list[int] = []
    while not fresh and time.monotonic() < deadline:
        after = viewers[1].collect(1.0).of("/tick")
        fresh = [m["tick"] for m in after if m["tick"] < last_tick]  # a new run counts anew
    assert fresh, "no /tick from the restarted robot within 60 s"
    back: list[str] = []
    deadline = time.monotonic() + 10  # liveliness and data travel apart
    while not back and time.monotonic() < deadline:
        logs = [m["message"] for m in viewers[1].collect(0.2).of("/log")]
        gone_at = logs.index("robot 'hexapod' went away; waiting for it to come back")
        back = [m for m in logs[gone_at:] if m == "robot 'hexapod' is alive"]
    assert back, logs
