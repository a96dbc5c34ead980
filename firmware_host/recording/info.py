"""The figures of ``gaitd log info`` (issue 7): what a person checks first in a run.

- duration: loop time from the first to the last tick [s]; rate: 1 / median ``dt``.
- gaps: places where the tick number jumps by more than one (ticks missing from the
  file: dropped by a recorder that fell behind, or lost to a crash), and how many
  ticks are missing in all.
- overruns: ticks whose ``dt`` exceeds 1.5 nominal periods (the loop missed at least
  one deadline, docs/design.md §2); lateness percentiles [µs].
- faults: ``/log`` messages at level error or fatal; warnings are counted.
- commands: how many, how many were refused (``reply.ok`` false), per verb.
- time per mode [s] and the gaits used; messages per channel.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from firmware_host.recording.reader import Recording

OVERRUN_FACTOR = 1.5
_ERROR, _WARNING = 4, 3


@dataclass(frozen=True)
class LogInfo:
    """Summary figures of one recording (units in the field names or the module doc)."""

    path: str
    robot_id: str
    software_version: str
    start_time: str
    duration_s: float
    ticks: int
    rate_hz: float
    gaps: int
    missing_ticks: int
    overruns: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float
    faults: tuple[str, ...]
    warnings: int
    commands: int
    commands_refused: int
    verbs: dict[str, int]
    mode_seconds: dict[str, float]
    gaits: tuple[str, ...]
    channels: dict[str, int]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize(recording: Recording) -> LogInfo:
    """The figures of ``recording`` (see the module docstring for their meaning)."""
    ticks = recording.ticks
    n = len(ticks)
    steps = np.diff(ticks.tick)
    period = float(np.median(ticks.dt)) if n else 0.0
    late = ticks.lateness_us
    modes: dict[str, float] = {}
    for mode, dt in zip(ticks.mode, ticks.dt.tolist(), strict=True):
        modes[mode] = modes.get(mode, 0.0) + dt
    return LogInfo(
        path=recording.path,
        robot_id=recording.robot_id,
        software_version=recording.software_version,
        start_time=recording.start_time,
        duration_s=float(ticks.t[-1] - ticks.t[0]) if n else 0.0,
        ticks=n,
        rate_hz=1.0 / period if period > 0 else 0.0,
        gaps=int(np.count_nonzero(steps > 1)),
        missing_ticks=int(np.sum(steps[steps > 1] - 1)),
        overruns=int(np.count_nonzero(ticks.dt > OVERRUN_FACTOR * period)) if n else 0,
        lateness_p50_us=float(np.percentile(late, 50)) if n else 0.0,
        lateness_p99_us=float(np.percentile(late, 99)) if n else 0.0,
        lateness_max_us=float(late.max()) if n else 0.0,
        faults=tuple(f"t={log.t:.3f} s {log.name}: {log.message}"
                     for log in recording.logs if log.level >= _ERROR),
        warnings=sum(log.level == _WARNING for log in recording.logs),
        commands=len(recording.commands),
        commands_refused=sum(not c.reply.get("ok", False) for c in recording.commands),
        verbs=dict(Counter(c.verb for c in recording.commands)),
        mode_seconds=modes,
        gaits=tuple(dict.fromkeys(ticks.gait)),
        channels=dict(sorted(recording.channel_counts.items())),
    )


def format_info(info: LogInfo, max_faults: int = 10) -> str:
    """The figures as lines of text for a terminal."""
    lines = [
        f"file          {info.path}",
        f"robot         {info.robot_id}   gaitd {info.software_version}",
        f"start         {info.start_time}",
        f"duration      {info.duration_s:.3f} s",
        f"ticks         {info.ticks} at {info.rate_hz:.1f} Hz",
        f"gaps          {info.gaps} ({info.missing_ticks} ticks missing)",
        f"overruns      {info.overruns} (dt > {OVERRUN_FACTOR} periods)",
        f"lateness      p50 {info.lateness_p50_us:.0f} µs, p99 {info.lateness_p99_us:.0f} µs, "
        f"max {info.lateness_max_us:.0f} µs",
        f"faults        {len(info.faults)} (warnings {info.warnings})",
    ]
    lines += [f"  {fault}" for fault in info.faults[:max_faults]]
    if len(info.faults) > max_faults:
        lines.append(f"  ... {len(info.faults) - max_faults} more")
    verbs = ", ".join(f"{verb} {count}" for verb, count in sorted(info.verbs.items()))
    lines.append(f"commands      {info.commands}, refused {info.commands_refused}"
                 + (f" ({verbs})" if verbs else ""))
    lines.append("modes         " + (", ".join(
        f"{mode or '-'} {seconds:.2f} s" for mode, seconds in info.mode_seconds.items()) or "-"))
    lines.append("gaits         " + (", ".join(g or "-" for g in info.gaits) or "-"))
    lines.append("channels      " + ", ".join(
        f"{topic} {count}" for topic, count in info.channels.items()))
    return "\n".join(lines)
