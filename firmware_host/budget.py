"""Bus budgets of a description at its control rate: what each bus must carry per second.

MIT CAN buses are checked with worst-case bit stuffing (``drivers.mit_can.budget``) and a
description that overbooks one is refused. LX-224HV buses are reported: when the position
writes of one tick do not fit a tick the driver writes every few ticks instead, so that is
a warning, not an error. Their reads are counted at the driver's prior turnaround per read
(``DEFAULT_REPLY_LATENCY_S``); at run time the driver measures the real one and plans with
that (``LX224Bus.turnaround``).
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.lx224.bus import DEFAULT_REPLY_LATENCY_S
from drivers.lx224.timing import sustainable_rate
from drivers.mit_can.budget import check_bus_budget
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError


@dataclass(frozen=True)
class BusBudget:
    bus: str
    line: str  # one line for a person
    warning: str | None  # set when the bus cannot carry a full cycle every tick


def bus_budgets(description: RobotDescription) -> list[BusBudget]:
    """One :class:`BusBudget` per bus; raises ConfigError naming an overbooked CAN bus."""
    rate = description.rate_hz
    period = 1.0 / rate
    out = []
    can_buses = [b for b in description.buses if b.type == "mit_can"]
    if can_buses:
        for bus in can_buses:
            joints = description.joints_on(bus.name)
            try:
                report = check_bus_budget(
                    {bus.name: len(joints)},
                    rate,
                    bus.bitrate,
                    reply_length=max(j.reply_length for j in joints),
                )
            except ValueError as err:
                raise ConfigError(description.source, f"buses.{bus.name}", str(err)) from err
            (load,) = report.buses
            out.append(
                BusBudget(
                    bus.name,
                    (
                        f"{bus.name}: MIT CAN {bus.channel}, {load.motors} motors, "
                        f"{load.frames_per_s:.0f} frames/s, {load.bits_per_s / 1e3:.0f} kbit/s of "
                        f"{bus.bitrate / 1e3:.0f} kbit/s worst case ({load.load:.0%} load)"
                    ),
                    None,
                )
            )
    for bus in description.buses:
        if bus.type != "lx224":
            continue
        n = len(description.joints_on(bus.name))
        r = sustainable_rate(n, period, bus.baud, DEFAULT_REPLY_LATENCY_S)
        line = (
            f"{bus.name}: LX-224HV {bus.port} at {bus.baud} baud, {n} servos: writes "
            f"{r.write_s * 1e3:.1f} ms of a {period * 1e3:.1f} ms tick, {r.reads_per_tick} "
            f"reads per tick, each position read at {r.position_rate_hz:.0f} Hz (at "
            f"{DEFAULT_REPLY_LATENCY_S * 1e3:g} ms turnaround per read until measured)"
        )
        warning = None
        if r.reads_per_tick == 0:
            warning = (
                f"{bus.name}: the writes of one tick ({r.write_s * 1e3:.1f} ms) do not "
                f"fit a {period * 1e3:.1f} ms tick; servos get new targets at most at "
                f"{r.max_tick_rate_hz:.0f} Hz and positions are not read"
            )
        out.append(BusBudget(bus.name, line, warning))
    return out
