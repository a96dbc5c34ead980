"""Bring a robot up, run the service, bring it down: shared by ``gaitd run`` and ``gaitd sim``.

Order matters (issue 5, docs/ref/runtime.md §4.2): the Zenoh session and the recorder process are
opened first, then the hardware, then real-time set-up of the control thread — so neither
Zenoh's threads nor the recorder inherit SCHED_FIFO — and the loop runs.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from controllers.gaits import gaits_for
from firmware_host import __version__
from firmware_host.app import build_locomotion, layout_of
from firmware_host.budget import bus_budgets
from firmware_host.buses import open_hardware
from firmware_host.description.model import RobotDescription
from firmware_host.hardware import PoseSource
from firmware_host.link.commands import CommandSpec
from firmware_host.link.config import LinkConfig, LinkOverrides
from firmware_host.link.robot import RobotLink
from firmware_host.realtime import apply_realtime, scheduling_restored
from firmware_host.recording.recorder import Recorder
from firmware_host.recording.records import RecordLayout
from firmware_host.service import RunSummary, Service
from firmware_host.service_io import ServiceLinks


def open_links(
    description: RobotDescription,
    *,
    network: bool,
    overrides: LinkOverrides | None = None,
    record: str | None = None,
    echo_log: bool = True,
) -> ServiceLinks:
    """The Zenoh link (if ``network``) and the recorder (to ``record``, a file or directory;
    None = no recording). Raises the link's or recorder's errors; opens nothing then."""
    link = None
    if network:
        config = LinkConfig.from_description(
            description.zenoh, description.robot_id, overrides, Path(description.source)
        )
        gaits = tuple(gaits_for(layout_of(description)))
        link = RobotLink.open(config, CommandSpec(gaits=gaits))
    recorder = None
    try:
        if record is not None:
            rec = description.recording
            layout = RecordLayout(
                description.robot_id,
                tuple(j.name for j in description.joints),
                tuple(leg.name for leg in description.legs),
            )
            recorder = Recorder.start(
                record,
                layout,
                description.text,
                __version__,
                rotate_bytes=int(rec.rotate_megabytes * 1e6),
                rotate_seconds=rec.rotate_minutes * 60.0,
            )
    except BaseException:
        if link is not None:
            link.close()
        raise
    return ServiceLinks(link, recorder, echo_log=echo_log, rate_hz=description.rate_hz)


def run_service(
    description: RobotDescription,
    links: ServiceLinks,
    duration: float | None = None,
    script: Callable[[Service], None] | None = None,
    *,
    device_pids: Sequence[int] = (),
    pose_source: PoseSource | None = None,
) -> RunSummary:
    """Open the hardware of ``description`` and run the service on it until it stops.
    ``device_pids``: processes on this host that simulate the devices (``gaitd sim``);
    ``pose_source``: the body's pose in the world for the recording (``gaitd sim``).

    Raises :class:`~firmware_host.description.reader.ConfigError` for a CAN bus the
    description overbooks, and the drivers' :class:`~drivers.errors.DeviceError` if the
    hardware cannot be brought up; then nothing has moved.
    """
    budgets = bus_budgets(description)
    locomotion = build_locomotion(description)
    with open_hardware(description, pose_source) as hardware, scheduling_restored():
        # A bus that cannot carry a tick's writes never reads a position, and the lost-joint
        # rule then stops the robot: say so first, in `gaitd sim` as in `gaitd run`.
        for budget in budgets:
            if budget.warning:
                links.log(0.0, "warning", budget.warning)
        rt = description.realtime
        report = apply_realtime(rt.priority, rt.lock_memory, rt.freeze_gc)
        if report.warning:
            links.log(0.0, "warning", report.warning)
        links.health = hardware.joint_health
        service = Service(description, hardware, locomotion, links, device_pids=device_pids)
        return service.run(duration=duration, script=script)


@dataclass(frozen=True)
class Travel:
    """What a simulated world knows of a run: how far the body got [m], whether it fell,
    and how long each stall of the world's plant lasted [s] (the host starved it: the
    body then jumps, and a fall may be the simulation's, not the controller's)."""

    distance: float
    fell: bool
    stalls: tuple[float, ...] = ()


def print_summary(
    summary: RunSummary, stream: TextIO = sys.stdout, travel: Travel | None = None
) -> None:
    """One line; ``travel`` adds what a simulated world knows."""
    faults = "; ".join(summary.faults) if summary.faults else "none"
    walked = "" if travel is None else (
        f"  distance {travel.distance:.2f} m  fell {'yes' if travel.fell else 'no'}"
    )
    if travel is not None and travel.stalls:
        walked += (f"  world stalled {len(travel.stalls)}× (longest {max(travel.stalls):.2f} s:"
                   " the host starved the simulation)")
    print(
        f"ticks {summary.ticks}  overruns {summary.overruns}  "
        f"lateness p99 {summary.lateness_p99_us:.0f} µs (max {summary.lateness_max_us:.0f} µs)"
        f"  final mode {summary.final_mode}  faults: {faults}{walked}",
        file=stream,
    )
