"""The status carries the active faults, from an estop until ``clear`` (issue 11 item 8):
a running service on simulated motors, an operator over Zenoh on loopback."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest
from loopback import free_endpoint
from mitservice import mit_quadruped

from firmware_host.link import OperatorConfig, OperatorLink, RobotView
from firmware_host.link.config import LinkOverrides
from firmware_host.link.operator import RobotFeed
from firmware_host.modes import Mode
from firmware_host.runner import open_links
from firmware_host.service import Service, walk_when_standing
from firmware_host.verbs.watch import WATCHED_STREAMS, render


def _until(feed: RobotFeed, done: Any, timeout: float = 30.0) -> RobotView:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        view = feed.poll()
        if view.status is not None and done(view.status):
            return view
        time.sleep(0.02)
    raise AssertionError(f"no such status within {timeout} s; last {view.status}")


@pytest.mark.slow
def test_a_watch_started_after_an_estop_shows_the_faults_until_clear() -> None:
    endpoint = free_endpoint()
    estopped, finished = threading.Event(), threading.Event()
    seen: dict[str, Any] = {}

    def operator() -> None:
        try:
            assert estopped.wait(60), "no estop"
            with OperatorLink.open(OperatorConfig.from_cli([endpoint], None)) as op:
                feed = op.feed("quadruped", WATCHED_STREAMS)  # started after the estop
                try:
                    view = _until(feed, lambda s: s.get("mode") == "estop")
                    seen["status"] = dict(view.status or {})
                    seen["frame"] = render(view, time.monotonic())
                    seen["clear"] = op.command("quadruped", "clear", {}, timeout=10.0)
                    seen["after"] = dict(_until(feed, lambda s: s["mode"] != "estop").status or {})
                finally:
                    feed.close()
        except BaseException as err:  # reported by the test below, not lost in a thread
            seen["error"] = err
        finally:
            finished.set()

    walk = walk_when_standing("walk")
    marks: dict[str, float] = {}

    def script(service: Service) -> None:
        walk(service)
        if service.mode is Mode.WALK and "silenced" not in marks and service.t > 1.0:
            rig.sims["leg1"].inject(2, silent=True)  # FR_thigh
            marks["silenced"] = time.time()
        if service.mode is Mode.ESTOP and not estopped.is_set():
            rig.sims["leg1"].inject(2, silent=False)  # back, but the fault stays until clear
            marks["estop"] = time.time()
            estopped.set()
        if finished.is_set():
            service.request_shutdown()

    with mit_quadruped(silence_s=1.0) as rig:
        links = open_links(
            rig.description, network=True, overrides=LinkOverrides(listen=(endpoint,)),
            echo_log=False,
        )
        thread = threading.Thread(target=operator, name="operator")
        thread.start()
        try:
            rig.run(duration=120.0, script=script, links=links)
        finally:
            estopped.set()
            thread.join()
    assert "error" not in seen, seen.get("error")
    [fault] = seen["status"]["faults"]
    assert fault["joint"] == "FR_thigh" and fault["reason"].startswith("no reply for ")
    assert marks["silenced"] < fault["since"] <= marks["estop"] + 1.0
    faults_line = seen["frame"].splitlines()[1]  # an e-stop's reason right under the header
    assert faults_line.startswith("E-STOP    FR_thigh: no reply for ")
    assert "(since " in faults_line
    clear = seen["clear"]
    assert clear.ok and clear.body["state"]["mode"] == "init"
    assert clear.body["state"]["faults"] == []
    assert seen["after"]["faults"] == []
