"""A bus that cannot carry a tick's writes is named when the service starts, in `gaitd sim`
as in `gaitd run`: at 250 Hz the hexapod's 115200-baud buses need 5.2 ms to write six
servos, so they never read a position, and the lost-joint rule would stop the robot
with nothing said about the rate."""

from __future__ import annotations

import pytest
from simrun import run_sim, shipped

pytestmark = pytest.mark.slow  # end-to-end: the service on its simulated devices


def test_the_service_names_a_bus_that_cannot_carry_the_rate_before_it_moves() -> None:
    run = run_sim(shipped("hexapod", rate_hz=250.0), duration=0.2)
    warnings = [(t, message) for t, level, message in run.log if level == "warning"]
    named = [t for t, message in warnings if "do not fit a 4.0 ms tick" in message]
    assert {f"bus{k}" for k in range(3)} <= {m.split(":")[0] for _, m in warnings}, warnings
    assert named and max(named) == 0.0, warnings  # before the first tick


def test_a_rate_the_buses_carry_has_no_such_warning() -> None:
    run = run_sim(shipped("hexapod"), duration=0.2)
    assert not [m for _, level, m in run.log if level == "warning" and "tick" in m], run.log
