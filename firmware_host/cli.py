"""The ``gaitd`` command line: one entry point, one module per verb.

Each verb lives in its own module under ``firmware_host.verbs`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``(args) -> int`` that returns the process exit code.
"""

from __future__ import annotations

import os

# One BLAS thread. The control loop is one Python thread by design (docs/design.md §2); OpenBLAS
# worker threads spin-wait for cores, and on a loaded 2-core machine that stalled single
# GD-CPG steps (a few 18×18 matrix products) for up to 4.7 s, against 24 ms with one
# thread. Set before anything imports numpy; an explicit setting by the user wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import importlib
import sys
from collections.abc import Sequence

from firmware_host import __version__

# Order here is the order ``gaitd --help`` lists the verbs in.
VERB_MODULES: tuple[str, ...] = (
    "firmware_host.verbs.run",
    "firmware_host.verbs.sim",
    "firmware_host.verbs.cmd",
    "firmware_host.verbs.watch",
    "firmware_host.verbs.list",
    "firmware_host.verbs.log",
    "firmware_host.verbs.plot",
    "firmware_host.verbs.replay",
    "firmware_host.verbs.check_config",
    "firmware_host.verbs.servo",
    "firmware_host.verbs.calibrate",
    "firmware_host.verbs.tune",
    "firmware_host.verbs.bench",
    "firmware_host.verbs.demo",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gaitd",
        description=(
            "Controller service for legged robots driven by gradient central pattern "
            "generators (GD-CPG, Zhang, Liu and Tan, Robotica 2024)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"gaitd {__version__}")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB")
    for module_name in VERB_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.verb is None:
        parser.print_help()
        return 2
    exit_code: int = args.func(args)
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
