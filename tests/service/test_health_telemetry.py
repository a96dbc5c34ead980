"""The service publishes each joint's health on ``telemetry/health`` (issue 14, for
``gaitd watch``): temperature, supply and missed replies as the drivers read them from the
simulated servos and motors over their real transports."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from loopback import free_endpoint
from simrun import shipped

from firmware_host.link import LinkOverrides, OperatorConfig, OperatorLink
from firmware_host.runner import open_links, run_service
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow  # a simulated robot stands up and walks down (~10 s)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_every_joint_has_its_health_on_the_link(robot: str, tmp_path: Path) -> None:
    description = shipped(robot)
    endpoint = free_endpoint()
    links = open_links(description, network=True, overrides=LinkOverrides(listen=(endpoint,)),
                       echo_log=False)
    seen: list[dict[str, object]] = []

    def watch() -> None:
        with OperatorLink.open(OperatorConfig.from_cli([endpoint], None)) as op:
            feed = op.feed(description.robot_id, ("health",))
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and len(seen) < 1:
                health = feed.poll().telemetry.get("health")
                if health is not None and all(health["responding"]):  # type: ignore[index]
                    seen.append(health)
                time.sleep(0.05)
            feed.close()

    try:
        with SimulatedRobot(description) as sim:
            watcher = threading.Thread(target=watch)
            watcher.start()
            run_service(sim.description, links, duration=4.0)
            watcher.join(timeout=30)
    finally:
        links.close()
    assert seen, "no telemetry/health with every joint answering"
    health = seen[0]
    names = [j.name for j in description.joints]
    assert health["name"] == names
    for key in ("temperature_c", "voltage_v", "missed", "responding"):
        assert len(health[key]) == len(names), key  # type: ignore[arg-type]
    temperatures = health["temperature_c"]
    assert all(isinstance(c, float) and 10 < c < 80 for c in temperatures)  # type: ignore[union-attr]
    volts = health["voltage_v"]
    if robot == "hexapod":  # LX-224HV servos report their supply; MIT motors do not
        assert all(isinstance(v, float) and 6 < v < 13 for v in volts)  # type: ignore[union-attr]
    else:
        assert volts == [None] * len(names)
    assert all(isinstance(m, int) and m >= 0 for m in health["missed"])  # type: ignore[union-attr]
