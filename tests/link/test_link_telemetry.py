"""Telemetry, status and log: per-stream rates, DROP, JSON, status on change and at 1 Hz."""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest
import zenoh
from linkrig import BareLink, TestRobot, receive

from firmware_host.link.encoding import encode_json
from firmware_host.link.rate import PeriodGate, TokenBucket


def test_period_gate_passes_every_fifth_tick_of_a_250_hz_loop() -> None:
    gate = PeriodGate(50.0)
    passed = [k for k in range(50) if gate.take(k / 250)]
    assert passed == list(range(0, 50, 5))


def test_period_gate_restarts_its_grid_after_a_gap_and_zero_means_off() -> None:
    gate = PeriodGate(10.0)
    assert gate.take(0.0) and not gate.take(0.05) and gate.take(0.1)
    assert gate.take(5.0) and not gate.take(5.05)  # no burst of missed events
    off = PeriodGate(0.0)
    assert not off.due(0.0) and not off.take(1e9)
    with pytest.raises(ValueError, match="finite number of Hz"):
        PeriodGate(-1.0)


def test_streams_of_one_rate_share_their_ticks(bare: Callable[..., BareLink]) -> None:
    rig = bare(telemetry={"joints": 50, "imu": 50, "cpg": 50, "loop": 10})
    ticks: dict[str, list[int]] = {s: [] for s in ("joints", "imu", "cpg", "loop")}
    for k in range(50):
        for stream, passed in ticks.items():
            if rig.link.publish(stream, {"tick": k}, now=k / 250):
                passed.append(k)
    every_fifth = list(range(0, 50, 5))
    assert ticks == {"joints": every_fifth, "imu": every_fifth, "cpg": every_fifth,
                     "loop": [0, 25]}


def test_token_bucket_allows_the_burst_then_the_rate() -> None:
    bucket = TokenBucket(rate=10.0, burst=3)
    assert [bucket.take(0.0) for _ in range(4)] == [True, True, True, False]
    assert not bucket.take(0.05) and bucket.take(0.1)
    taken = sum(bucket.take(1.0 + k / 1000) for k in range(1000))
    assert 3 + 10 - 1 <= taken <= 3 + 10  # refill was capped at the burst
    with pytest.raises(ValueError, match="positive"):
        TokenBucket(rate=0.0, burst=1)


def test_json_encoding_writes_numpy_and_nulls_for_non_finite_numbers() -> None:
    data = encode_json({"a": np.array([1.5, np.nan]), "b": math.inf, "c": np.float64(2.0),
                        "d": [1, {"e": -math.inf}]})
    assert json.loads(data) == {"a": [1.5, None], "b": None, "c": 2.0, "d": [1, {"e": None}]}
    assert b"NaN" not in data and b"Infinity" not in data


def collect(session: zenoh.Session, key: str, seconds: float) -> list[zenoh.Sample]:
    subscriber = session.declare_subscriber(key, zenoh.handlers.FifoChannel(4096))
    try:
        time.sleep(seconds)
        samples = []
        while (sample := subscriber.try_recv()) is not None:
            samples.append(sample)
        return samples
    finally:
        subscriber.undeclare()


def test_each_stream_runs_at_its_configured_rate_and_zero_turns_it_off(
    robots: Callable[..., TestRobot], raw_session_factory: Callable[[str], zenoh.Session]
) -> None:
    rates = {"joints": 20, "imu": 0, "cpg": 100, "loop": 5}
    robot = robots("hexapod", table={"telemetry": rates})
    session = raw_session_factory(robot.endpoint)
    time.sleep(0.3)
    seconds = 2.0
    samples = collect(session, "gaitd/hexapod/telemetry/**", seconds)
    counts = Counter(str(s.key_expr).rsplit("/", 1)[1] for s in samples)
    assert counts["imu"] == 0
    for stream in ("joints", "cpg", "loop"):
        expected = rates[stream] * seconds
        assert 0.7 * expected <= counts[stream] <= 1.15 * expected + 1, (stream, counts)
    joints = next(s for s in samples if str(s.key_expr).endswith("/joints"))
    assert joints.encoding == zenoh.Encoding.APPLICATION_JSON
    assert joints.congestion_control == zenoh.CongestionControl.DROP
    body = json.loads(joints.payload.to_bytes())
    assert body["joints"]["measured"] == [None] * 18  # NaN measurements arrive as null
    assert len(body["joints"]["target"]) == 18


def test_unchanged_status_goes_out_once_per_second(bare: Callable[..., BareLink]) -> None:
    rig = bare()
    subscriber = rig.session.declare_subscriber("gaitd/hexapod/status",
                                                zenoh.handlers.FifoChannel(64))
    rig.delivered()  # the robot has the subscriber's declaration, sent before the barrier
    sent = [rig.link.status({"mode": "rest"}, now=t / 250) for t in range(1000)]  # 4 s
    sent_on_change = rig.link.status({"mode": "walk"}, now=1000 / 250)
    assert [k for k, s in enumerate(sent) if s] == [0, 250, 500, 750]
    assert sent_on_change
    assert rig.link.status({"mode": "end"}, now=1001 / 250)  # a marker: the last one sent
    modes: list[str] = []
    while not modes or modes[-1] != "end":
        modes.append(json.loads(receive(subscriber, "status").payload.to_bytes())["mode"])
    assert modes == ["rest"] * 4 + ["walk", "end"]
    subscriber.undeclare()


def test_log_events_and_programming_errors(bare: Callable[..., BareLink]) -> None:
    rig = bare()
    subscriber = rig.session.declare_subscriber("gaitd/hexapod/log",
                                                zenoh.handlers.FifoChannel(8))
    rig.delivered()  # the robot has the subscriber's declaration, sent before the barrier
    before = time.time()
    rig.link.log("warning", "servo 7 at 58 °C")
    sample = receive(subscriber, "the log event")
    event = json.loads(sample.payload.to_bytes())
    assert (event["level"], event["message"]) == ("warning", "servo 7 at 58 °C")
    assert before <= event["time"] <= time.time()
    with pytest.raises(ValueError, match="unknown log level 'loud'"):
        rig.link.log("loud", "x")
    with pytest.raises(ValueError, match="unknown telemetry stream 'joint'"):
        rig.link.publish("joint", {}, now=0.0)
    subscriber.undeclare()
