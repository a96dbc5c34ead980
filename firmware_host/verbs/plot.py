"""``gaitd plot FILE -o OUT.png``: gait diagram, joint curves and attitude (issue 7)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_host.recording.plot import plot_recording
from firmware_host.recording.reader import RecordingError, read_recording


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "plot",
        help="draw a recording: gait diagram, joint curves, attitude",
        description="Draw one recording into a PNG: the gait diagram (a bar per leg "
                    "while it supports, a dashed line while it swings, as the paper's "
                    "Fig. 12 and 15), the joint targets per joint role and leg, and the "
                    "body attitude over time. Exit status 1 if the file cannot be read "
                    "or the window holds no tick.",
    )
    parser.add_argument("file", type=Path, metavar="FILE", help="an MCAP file written by gaitd")
    parser.add_argument("-o", "--output", type=Path, metavar="OUT.png", required=True,
                        help="the PNG to write")
    parser.add_argument("--start", type=float, metavar="S",
                        help="first second to draw (loop time; default: the start)")
    parser.add_argument("--end", type=float, metavar="S",
                        help="last second to draw (default: the end)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        out = plot_recording(read_recording(args.file), args.output, start=args.start,
                             end=args.end)
    except (RecordingError, ValueError) as err:
        print(f"gaitd plot: {err}", file=sys.stderr)
        return 1
    except OSError as err:
        print(f"gaitd plot: cannot write {args.output}: {err.strerror or err}", file=sys.stderr)
        return 1
    print(out)
    return 0
