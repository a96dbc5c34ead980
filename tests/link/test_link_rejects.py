"""Every refused command changes nothing and gets exactly one error reply (issue 6).

Each case goes through the real link on loopback: a bare Zenoh session sends the query,
the test robot's loop polls it, and the test checks the reply count, that it is an error
reply (``reply_err``) with an actionable reason, and that the robot's state is unchanged.
"""

from __future__ import annotations

import pytest
import zenoh
from linkrig import TestRobot, raw_get

from firmware_host.link import OperatorLink
from firmware_host.link.commands import MAX_PAYLOAD_BYTES

BAD_QUERIES = [
    pytest.param("cmd/speed", b'{"speed": 0.8', "not valid JSON", id="malformed-json"),
    pytest.param("cmd/speed", b"\xff\xfe", "not UTF-8", id="not-utf8"),
    pytest.param("cmd/speed", b"[0.8]", "must be a JSON object", id="not-an-object"),
    pytest.param("cmd/sprint", b"{}", "unknown verb 'sprint'; known: amplitude", id="unknown-verb"),
    pytest.param(
        "cmd/speed", b'{"speed": 0.8, "sped": 1}', "unknown field 'sped'", id="unknown-field"
    ),
    pytest.param("cmd/stop", b'{"now": true}', "allowed fields: none", id="field-on-bare-verb"),
    pytest.param("cmd/speed", b"{}", "needs field 'speed'", id="missing-field"),
    pytest.param(
        "cmd/speed",
        b'{"speed": "fast"}',
        "must be a number, got string 'fast'",
        id="wrong-type-string",
    ),
    pytest.param(
        "cmd/speed", b'{"speed": true}', "must be a number, got boolean", id="wrong-type-bool"
    ),
    pytest.param("cmd/gait", b'{"gait": 2}', "must be a gait name", id="wrong-type-gait"),
    pytest.param("cmd/speed", b'{"speed": NaN}', "NaN is not allowed", id="nan"),
    pytest.param("cmd/heading", b'{"heading": Infinity}', "Infinity is not allowed", id="inf"),
    pytest.param("cmd/speed", b'{"speed": 1e999}', "must be a finite number", id="overflow"),
    pytest.param("cmd/speed", b'{"speed": 2.5}', "speed 2.5 is outside 0.1 … 2", id="too-high"),
    pytest.param("cmd/speed", b'{"speed": 0}', "speed 0 is outside 0.1 … 2", id="zero-speed"),
    pytest.param("cmd/heading", b'{"heading": -4}', "heading -4 is outside", id="too-low"),
    pytest.param("cmd/walk", b'{"lease": 0}', "lease 0 is outside 0.1 … 60 s", id="lease-range"),
    pytest.param(
        "cmd/walk",
        b'{"speed": 0.5, "gait": "gallop"}',
        "unknown gait 'gallop'",
        id="walk-with-a-bad-setting",
    ),
    pytest.param(
        "cmd/gait",
        b'{"gait": "trott"}',
        "unknown gait 'trott'; known: tripod, tetrapod, wave",
        id="unknown-gait",
    ),
    pytest.param("cmd/speed", b'{"speed": 1, "speed": 1.5}', "given twice", id="duplicate"),
    pytest.param(
        "cmd/stop",
        b'{"pad": "' + b"x" * MAX_PAYLOAD_BYTES + b'"}',
        f"limited to {MAX_PAYLOAD_BYTES}",
        id="oversized",
    ),
    pytest.param("cmd/speed?speed=1", None, "selector parameters", id="selector-parameters"),
    pytest.param("cmd/gait/trot", b"{}", "one verb", id="two-segments"),
    pytest.param("cmd/*", b"{}", "one verb", id="wildcard-verb"),
]


@pytest.mark.parametrize(("suffix", "payload", "reason"), BAD_QUERIES)
def test_bad_query_is_refused_once_and_changes_nothing(
    robot: TestRobot, raw_session: zenoh.Session, suffix: str, payload: bytes | None, reason: str
) -> None:
    before = robot.snapshot()
    replies = raw_get(raw_session, f"gaitd/hexapod/{suffix}", payload)
    assert len(replies) == 1, replies
    is_ok, body = replies[0]
    assert not is_ok
    assert body["ok"] is False
    assert reason in body["error"]
    assert robot.snapshot() == before
    assert robot.link.counters.commands == 0


def test_wildcard_robot_id_is_refused(robot: TestRobot, raw_session: zenoh.Session) -> None:
    before = robot.snapshot()
    replies = raw_get(raw_session, "gaitd/*/cmd/estop", b"{}")
    assert [(ok, "must name this robot" in body["error"]) for ok, body in replies] == [
        (False, True)
    ]
    assert robot.snapshot() == before


def test_mode_forbidden_command_is_refused_and_changes_nothing(
    robot: TestRobot, operator: OperatorLink
) -> None:
    assert operator.command("hexapod", "estop", {}, timeout=3).ok
    before = robot.snapshot()
    reply = operator.command("hexapod", "walk", {}, timeout=3)
    assert not reply.ok
    assert reply.error == "in estop: 'walk' is not allowed; send 'clear' first"
    assert reply.answers == 1
    assert robot.snapshot() == before
    assert operator.command("hexapod", "clear", {}, timeout=3).ok
    assert operator.command("hexapod", "walk", {}, timeout=3).body["state"]["mode"] == "walk"
