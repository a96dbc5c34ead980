"""Who went quiet: the device side alone, or everything behind a starved host?

``Hardware.bus_kept_answering_others`` keeps "host too busy" off a joint whose own motor
stopped answering while its bus served the others. It must not claim that for a device
side that merely stalled: such a device answers its backlog late but in order, so a
neighbour's late reply to an old request proves nothing about a newer one. Real service,
real MIT driver, simulated motors on python-can ``virtual`` buses.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
from mitservice import mit_quadruped

from firmware_host.service import Service, walk_when_standing

LATE_S = 0.06  # more than half the silence rule, less than all of it
SILENCE_S = 0.1


def _wait_for(condition: Callable[[], bool], timeout: float = 2.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "the simulated motors never took the frame"
        time.sleep(0.0005)


def _lost_at_estop(act: str) -> dict[str, bool]:
    """Walk, then on bus leg0 (FL_hip, FL_thigh, FL_knee) either stall the device side in
    the middle of a tick's requests or silence the hip alone; per lost joint at the
    e-stop, whether its bus kept answering the others."""
    marks: dict[str, int] = {}
    lost: dict[str, bool] = {}
    walk = walk_when_standing("walk")

    with mit_quadruped(silence_s=SILENCE_S) as rig:
        sim = rig.sims["leg0"]

        def script(service: Service) -> None:
            walk(service)
            if service.mode.value == "walk" and service.t > 1.5 and "acted" not in marks:
                marks["acted"] = service.tick
                if act == "stall":  # this tick's knee reply comes LATE_S late, then none
                    marks["knee frames"] = sim.motor(3).frames_accepted
                    sim.inject(3, delay=LATE_S)
                else:
                    sim.inject(1, silent=True)
            if act == "stall" and marks.get("acted") == service.tick - 1:
                # This tick has sent nothing yet: once the sim has taken the knee's frame
                # of the tick before, the device side stalls right after it.
                _wait_for(lambda: sim.motor(3).frames_accepted > marks["knee frames"])
                for can_id in (1, 2, 3):
                    sim.inject(can_id, silent=True)
            if service.mode.value == "estop" and not lost:
                lost.update(
                    (f.joint, service.hardware.bus_kept_answering_others(f.joint))
                    for f in service.hardware.lost_joints()
                )

        service = rig.run(4.0, script=script)
    assert "acted" in marks, f"the quadruped never walked: {service.summary}"
    return lost


@pytest.mark.slow
def test_a_device_side_that_stalls_mid_tick_is_not_told_to_have_skipped_a_joint() -> None:
    # The knee's late reply answers a request older than the hip's unanswered one.
    lost = _lost_at_estop("stall")
    assert lost == {"FL_hip": False, "FL_thigh": False}, lost


@pytest.mark.slow
def test_a_motor_that_stops_while_its_bus_answers_the_others_is_told_apart() -> None:
    assert _lost_at_estop("silent hip") == {"FL_hip": True}
