"""The real service on the quadruped's real MIT driver against simulated motors on
in-process python-can ``virtual`` buses, with a spy on every bus that sees each frame.

Frames are attributed to ticks from the service's own script hook: it runs at the start
of every tick, so what a spy received since the previous call was sent during the previous
tick (or by the step between the two ticks, where arming happens).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from contextlib import ExitStack, closing, contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import can

from drivers.mit_can.codec import MitCommand, parse_special, unpack_command
from drivers.mit_can.models import limits_for
from firmware_host.app import build_locomotion
from firmware_host.buses import open_hardware
from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.description.model import FaultPolicy, RobotDescription
from firmware_host.service import Service
from firmware_host.service_io import ServiceLinks
from firmware_host.simulation import POWER_UP_FOLD
from sim_stub.mit_motor import SimMitMotors, SimMotorSpec

_channels = itertools.count()


@dataclass
class TickFrames:
    """What one tick did: the mode it ended in, and the host's frames per (bus, CAN ID)."""

    tick: int
    mode: str
    sent: dict[tuple[str, int], list[bytes]] = field(default_factory=dict)
    replied: set[tuple[str, int]] = field(default_factory=set)


@dataclass
class MitRig:
    description: RobotDescription
    sims: dict[str, SimMitMotors]
    spies: dict[str, can.BusABC]
    ticks: list[TickFrames] = field(default_factory=list)
    before_loop: TickFrames | None = None  # frames sent while the hardware was opened

    def drain(self, tick: int, mode: str) -> TickFrames:
        record = TickFrames(tick, mode)
        for name, spy in self.spies.items():
            while (msg := spy.recv(timeout=0)) is not None:
                if msg.is_error_frame:
                    continue
                if msg.arbitration_id == 0:  # a reply: data[0] is the motor's ID
                    record.replied.add((name, msg.data[0]))
                else:
                    record.sent.setdefault((name, msg.arbitration_id), []).append(
                        bytes(msg.data)
                    )
        return record

    def command(self, bus: str, can_id: int, data: bytes) -> MitCommand | None:
        """A command frame in motor units; None for a special frame."""
        if parse_special(data) is not None:
            return None
        joint = next(j for j in self.description.joints_on(bus) if j.device_id == can_id)
        return unpack_command(limits_for(joint.motor_model), data)

    def run(
        self,
        duration: float,
        script: Callable[[Service], None] | None = None,
        locomotion: Any = None,
        links: ServiceLinks | None = None,
    ) -> Service:
        """Open the hardware, run the service ``duration`` s (then its walk-down); the
        ``links`` given are closed afterwards."""
        links = links or ServiceLinks(echo_log=False)
        with open_hardware(self.description) as hardware, closing(links):
            self.before_loop = self.drain(-1, "opened")
            loco = locomotion or build_locomotion(self.description)
            service = Service(self.description, hardware, loco, links)

            def each_tick(s: Service) -> None:
                self.ticks.append(self.drain(s.tick - 1, s.mode.value))
                if script is not None:
                    script(s)

            service.run(duration=duration, script=each_tick)
        return service


@contextmanager
def mit_quadruped(
    rate_hz: float = 100.0, silence_s: float = 20.0, standup_s: float = 0.5
) -> Iterator[MitRig]:
    """The shipped quadruped on virtual CAN buses with threaded simulated motors."""
    base = load_description(shipped_description_path("quadruped"))
    with ExitStack() as stack:
        buses, sims, spies = [], {}, {}
        for bus in base.buses:
            channel = f"mitservice-{bus.name}-{next(_channels)}"
            device = stack.enter_context(can.Bus(interface="virtual", channel=channel))
            spies[bus.name] = stack.enter_context(can.Bus(interface="virtual", channel=channel))
            specs = [
                SimMotorSpec(
                    can_id=j.device_id,
                    model=j.motor_model,
                    reply_length=j.reply_length,
                    position=j.sign
                    * (j.neutral + POWER_UP_FOLD * (j.lower - j.neutral) - j.zero_offset),
                    inertia=0.05,
                    damping=0.5,
                )
                for j in base.joints_on(bus.name)
            ]
            sim = SimMitMotors(device, specs)
            sim.start()
            stack.callback(sim.close)
            sims[bus.name] = sim
            buses.append(replace(bus, interface="virtual", channel=channel, options=()))
        description = replace(
            base,
            buses=tuple(buses),
            imu=None,
            rate_hz=rate_hz,
            standup_seconds=standup_s,
            faults=FaultPolicy(silent_seconds_to_estop=silence_s),
        )
        yield MitRig(description, sims, spies)
