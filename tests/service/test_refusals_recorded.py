"""A command the link refuses for its values is recorded in ``/command`` like a refusal of
the loop's own (a mode that forbids it), with what was sent and why (issue 14).

The real service runs the simulated hexapod with its Zenoh link on loopback and a real
MCAP recording; an operator in another thread sends one good command and three bad ones.
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from loopback import free_endpoint
from simrun import shipped

from firmware_host.link import LinkOverrides, OperatorConfig, OperatorLink
from firmware_host.recording.reader import read_recording
from firmware_host.runner import open_links, run_service
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow  # a simulated robot stands up and walks down (~10 s)

SENT: list[tuple[str, dict[str, object]]] = [
    ("speed", {"speed": 0.8}),  # accepted
    ("speed", {"speed": -1}),  # out of range: the link refuses it
    ("gait", {"gait": "moonwalk"}),  # unknown gait: the link refuses it
    ("speed", {"speed": float("nan")}),  # sent as NaN, not a number: the link refuses it
    ("clear", {}),  # not in estop: the loop refuses it
]


def test_link_refusals_are_recorded_with_the_loop_refusals(tmp_path: Path) -> None:
    description = shipped("hexapod")
    endpoint = free_endpoint()
    path = tmp_path / "run.mcap"
    links = open_links(description, network=True, overrides=LinkOverrides(listen=(endpoint,)),
                       record=str(path), echo_log=False)
    replies: list[bool] = []

    def operator() -> None:
        with OperatorLink.open(OperatorConfig.from_cli([endpoint], None)) as op:
            for verb, args in SENT:
                replies.append(op.command("hexapod", verb, args, timeout=10).ok)

    try:
        with SimulatedRobot(description) as sim:
            sender = threading.Thread(target=operator)
            sender.start()
            run_service(sim.description, links, duration=3.0)
            sender.join(timeout=30)
    finally:
        links.close()
    assert replies == [True, False, False, False, False]
    got = [(c.verb, dict(c.args), c.reply["ok"], c.reply.get("error", ""))
           for c in read_recording(path).commands]
    assert [g[:3] for g in got] == [
        ("speed", {"speed": 0.8}, True),
        ("speed", {"speed": -1}, False),
        ("gait", {"gait": "moonwalk"}, False),
        ("speed", {"payload": '{"speed": NaN}'}, False),
        ("clear", {}, False),
    ]
    assert "speed" in got[1][3] and "-1" in got[1][3]
    assert got[2][3].startswith("unknown gait 'moonwalk'; known: tripod, tetrapod, wave")
    assert "NaN" in got[3][3]
    assert "clear" in got[4][3]
