"""ACK content, exactly one reply per query, bounded work per poll (issue 6, "Robot side")."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any

import pytest
import zenoh
from linkrig import BareLink, TestRobot, decode

from firmware_host.link import OperatorLink
from firmware_host.link.robot import QUERIES_PER_POLL


def replies(handler: Iterable[zenoh.Reply]) -> list[tuple[bool, dict[str, Any]]]:
    return [decode(reply) for reply in handler]


def test_ack_carries_the_tick_and_the_resulting_state(
    robot: TestRobot, operator: OperatorLink
) -> None:
    reply = operator.command("hexapod", "gait", {"gait": "wave"}, timeout=3)
    assert reply.ok and reply.answers == 1
    assert set(reply.body) == {"ok", "tick", "state"}
    assert isinstance(reply.body["tick"], int) and reply.body["tick"] >= 0
    assert reply.body["state"] == {
        "mode": "rest", "gait": "wave", "speed": 1.0, "amplitude": 1.0, "heading": 0.0,
    }
    speed = operator.command("hexapod", "speed", {"speed": 1}, timeout=3)
    assert speed.body["state"]["speed"] == 1.0 and isinstance(speed.body["state"]["speed"], float)
    assert speed.body["tick"] > reply.body["tick"]
    assert robot.snapshot()["applied"] == [("gait", {"gait": "wave"}), ("speed", {"speed": 1.0})]


def test_empty_payload_means_no_arguments(bare: Callable[..., BareLink]) -> None:
    rig = bare()
    pending = rig.session.get("gaitd/hexapod/cmd/stop", timeout=3)  # no payload at all
    (command,) = rig.poll()
    assert (command.verb, command.args) == ("stop", {})
    command.accept(5, {"mode": "stand"})
    assert replies(pending) == [(True, {"ok": True, "tick": 5, "state": {"mode": "stand"}})]


def test_reject_sends_one_error_reply_and_a_second_answer_is_a_bug(
    bare: Callable[..., BareLink],
) -> None:
    rig = bare()
    pending = rig.send("walk")
    (command,) = rig.poll()
    command.reject("in estop: send 'clear' first")
    with pytest.raises(RuntimeError, match="already answered"):
        command.accept(1, {})
    assert replies(pending) == [(False, {"ok": False, "error": "in estop: send 'clear' first"})]
    assert command.reply == {"ok": False, "error": "in estop: send 'clear' first"}


def test_a_command_the_service_forgets_is_refused_at_the_next_poll(
    bare: Callable[..., BareLink],
) -> None:
    rig = bare()
    pending = rig.send("stand")
    (forgotten,) = rig.poll()
    assert rig.link.poll(4) == []
    assert forgotten.answered
    ((ok, body),) = replies(pending)
    assert not ok and "did not answer" in body["error"]
    assert rig.link.counters.unanswered == 1


def test_max_commands_leaves_the_rest_queued_in_order(bare: Callable[..., BareLink]) -> None:
    rig = bare(command_burst=50)
    pending = [rig.send("heading", json.dumps({"heading": i / 10}).encode()) for i in range(6)]
    first = rig.poll(max_commands=2)
    assert [c.args["heading"] for c in first] == [0.0, 0.1]
    for command in first:
        command.accept(1, {})
    rest = rig.poll()
    assert [c.args["heading"] for c in rest] == [0.2, 0.3, 0.4, 0.5]
    for command in rest:
        command.accept(2, {})
    assert [len(replies(p)) for p in pending] == [1] * 6


def test_one_poll_handles_a_bounded_number_of_queries(bare: Callable[..., BareLink]) -> None:
    rig = bare()
    count = QUERIES_PER_POLL + 8
    pending = [rig.send("sprint") for _ in range(count)]  # all refused: unknown verb
    handled = 0
    while handled < count:
        before = rig.link.counters.refused
        assert rig.link.poll(4) == []
        handled += rig.link.counters.refused - before
        assert rig.link.counters.refused - before <= QUERIES_PER_POLL
    assert all(len(replies(p)) == 1 for p in pending)


def test_close_refuses_queued_and_unanswered_commands(bare: Callable[..., BareLink]) -> None:
    rig = bare()
    taken = rig.send("stand")
    (command,) = rig.poll()
    queued = rig.send("walk")
    rig.delivered()
    rig.link.close()
    assert command.answered
    for pending in (taken, queued):
        ((ok, body),) = replies(pending)
        assert not ok and "shutting down" in body["error"]
