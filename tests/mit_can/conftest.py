"""Fixtures for the MIT CAN tests: ``rig(...)`` builds legs of real drivers and sim motors."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator

import can
import pytest
from mitcan_rig import Leg, Rig, RigFactory, leg_joints

from drivers.mit_can import MitCanDriver, MotorJoint
from sim_stub.mit_motor import SimHostAdapter, SimMitMotors, SimMotorSpec

_serial = itertools.count()


@pytest.fixture
def rig(request: pytest.FixtureRequest) -> Iterator[RigFactory]:
    """``rig(n_legs=1, specs=None, adapter=False)`` → :class:`Rig`; torn down afterwards.

    ``specs`` maps a leg index to its sim motor specs (default: IDs 1–3, positions
    inside the joint limits). ``adapter=True`` gives the driver a :class:`SimHostAdapter`.
    """
    buses: list[can.BusABC] = []
    sims: list[SimMitMotors] = []

    def build(
        n_legs: int = 1,
        specs: dict[int, list[SimMotorSpec]] | None = None,
        adapter: bool = False,
        joints: Callable[[str], list[MotorJoint]] = leg_joints,
    ) -> Rig:
        legs = []
        for i in range(n_legs):
            channel = f"mitcan-{request.node.name}-{next(_serial)}"
            host: can.BusABC = (
                SimHostAdapter(channel)
                if adapter
                else can.Bus(interface="virtual", channel=channel)
            )
            device = can.Bus(interface="virtual", channel=channel)
            spy = can.Bus(interface="virtual", channel=channel)
            buses.extend((host, device, spy))
            leg_specs = (specs or {}).get(i) or [
                SimMotorSpec(1, position=0.1 * i),
                SimMotorSpec(2, position=-0.2 - 0.1 * i),  # sign −1: joint +0.2 + 0.1 i
                SimMotorSpec(3, position=1.0 + 0.1 * i),  # zero −2.6: joint −1.6 + 0.1 i
            ]
            sim = SimMitMotors(device, leg_specs)
            sims.append(sim)
            driver = MitCanDriver(host, joints(f"leg{i}"), name=f"leg{i}")
            legs.append(Leg(channel, host, device, spy, driver, sim))
        return Rig(legs)

    yield build
    for sim in sims:
        sim.close()
    for bus in buses:
        bus.shutdown()
