"""``gaitd demo``: print a gait from the controller alone, no hardware, no service."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="print a gait computed by the controller alone (no hardware)",
        description="Step the controller and print per-leg phase and thigh signal.",
    )
    parser.add_argument("--duration", type=float, default=3.0, help="seconds to run (default 3)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(f"controller demo placeholder for {args.duration} s")
    return 0
