"""``gaitd log info|recover FILE``: look into a recording, or rebuild a torn one (issue 7)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from firmware_host.recording.info import format_info, summarize
from firmware_host.recording.reader import RecordingError, read_recording
from firmware_host.recording.recover import recover

EXIT_LOSSY = 3


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "log",
        help="summarize a recording, or recover one torn by a crash",
        description="Tools for the MCAP recordings gaitd writes (one file per run or "
                    "rotation).",
    )
    tools = parser.add_subparsers(dest="log_verb", metavar="TOOL", required=True)
    info = tools.add_parser(
        "info",
        help="duration, ticks, gaps, overruns, faults, commands, per-channel counts",
        description="Print the figures of one recording: duration, tick count and rate, "
                    "gaps in the tick numbers, overruns (dt above 1.5 periods), lateness, "
                    "faults (error-level log messages), commands, time per mode, gaits "
                    "and messages per channel. Exit status 1 if the file cannot be read.",
    )
    info.add_argument("file", type=Path, metavar="FILE", help="an MCAP file written by gaitd")
    info.add_argument("--json", action="store_true", help="print the figures as JSON")
    info.set_defaults(func=run_info)
    rec = tools.add_parser(
        "recover",
        help="rebuild a valid file from everything readable in a torn one",
        description="Read FILE record by record up to where it is torn and write every "
                    "readable schema, channel, message, metadata and attachment into a "
                    "new, complete file with a fresh summary. Exit status 0 if nothing "
                    "was lost, 3 if the file was torn or damaged (what was readable is "
                    "kept), 1 if nothing could be read.",
    )
    rec.add_argument("file", type=Path, metavar="FILE", help="the torn MCAP file")
    rec.add_argument("-o", "--output", type=Path, metavar="OUT",
                     help="where to write (default: FILE with '.recovered.mcap')")
    rec.set_defaults(func=run_recover)


def run_info(args: argparse.Namespace) -> int:
    try:
        info = summarize(read_recording(args.file))
    except RecordingError as err:
        print(f"gaitd log info: {err}", file=sys.stderr)
        return 1
    print(json.dumps(info.as_dict(), indent=2) if args.json else format_info(info))
    return 0


def run_recover(args: argparse.Namespace) -> int:
    source: Path = args.file
    output: Path = args.output or source.with_name(source.stem + ".recovered.mcap")
    if output.resolve() == source.resolve():
        print("gaitd log recover: OUT must differ from FILE", file=sys.stderr)
        return 1
    try:
        report = recover(source, output)
    except RecordingError as err:
        print(f"gaitd log recover: {err}", file=sys.stderr)
        return 1
    topics = ", ".join(f"{topic} {n}" for topic, n in sorted(report.topics.items()))
    print(f"{output}: {report.messages} messages ({topics or 'none'}), "
          f"{report.metadata} metadata, {report.attachments} attachments")
    if report.complete:
        print(f"{source} was complete: nothing lost")
        return 0
    print(f"{source} was torn: {report.tail_bytes} bytes at the end unreadable, "
          f"{report.damaged_chunks} damaged chunks (their complete messages kept)")
    return EXIT_LOSSY if report.messages else 1
