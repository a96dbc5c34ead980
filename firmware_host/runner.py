"""Bring a robot up, run the service, bring it down: shared by ``gaitd run`` and ``gaitd sim``."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from firmware_host.app import build_locomotion
from firmware_host.buses import open_hardware
from firmware_host.description.model import RobotDescription
from firmware_host.realtime import apply_realtime
from firmware_host.service import RunSummary, Service
from firmware_host.service_io import ServiceLinks


def run_service(
    description: RobotDescription,
    links: ServiceLinks,
    duration: float | None = None,
    script: Callable[[Service], None] | None = None,
    on_ready: Callable[[Service], None] | None = None,
) -> RunSummary:
    """Open the hardware of ``description`` and run the service on it until it stops.

    The links (network session, recorder) are already open: real-time set-up comes after
    them so that Zenoh's threads do not inherit SCHED_FIFO (reference §4.2). Raises the
    drivers' :class:`~drivers.errors.DeviceError` if the hardware cannot be brought up.
    """
    locomotion = build_locomotion(description)
    with open_hardware(description) as hardware:
        rt = description.realtime
        report = apply_realtime(rt.priority, rt.lock_memory, rt.freeze_gc)
        if report.warning:
            links.log(0.0, "warning", report.warning)
        service = Service(description, hardware, locomotion, links)
        if on_ready is not None:
            on_ready(service)
        return service.run(duration=duration, script=script)


def print_summary(summary: RunSummary, stream: TextIO = sys.stdout) -> None:
    faults = "; ".join(summary.faults) if summary.faults else "none"
    print(
        f"ticks {summary.ticks}  overruns {summary.overruns}  "
        f"lateness p99 {summary.lateness_p99_us:.0f} µs (max {summary.lateness_max_us:.0f} µs)"
        f"  final mode {summary.final_mode}  faults: {faults}",
        file=stream,
    )
