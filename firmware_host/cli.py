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
import logging
import sys
from collections.abc import Sequence

from firmware_host import __version__
from firmware_host.extras import MissingExtraError, missing_extra, require_for_verb

# verb -> its module; the order here is the order ``gaitd --help`` lists them in.
VERBS: dict[str, str] = {
    "run": "firmware_host.verbs.run",
    "sim": "firmware_host.verbs.sim",
    "cmd": "firmware_host.verbs.cmd",
    "watch": "firmware_host.verbs.watch",
    "list": "firmware_host.verbs.list",
    "log": "firmware_host.verbs.log",
    "plot": "firmware_host.verbs.plot",
    "replay": "firmware_host.verbs.replay",
    "check-config": "firmware_host.verbs.check_config",
    "servo": "firmware_host.verbs.servo",
    "calibrate": "firmware_host.verbs.calibrate",
    "tune": "firmware_host.verbs.tune",
    "bench": "firmware_host.verbs.bench",
    "demo": "firmware_host.verbs.demo",
    "foxglove": "firmware_host.verbs.foxglove",
    "urdf": "firmware_host.verbs.urdf",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line, or with ``only``, the top level and that one verb: a verb
    imports what it runs on (MuJoCo, matplotlib, the drivers), and ``gaitd cmd`` should
    not pay a second for the twin it never uses."""
    parser = argparse.ArgumentParser(
        prog="gaitd",
        description=(
            "Controller service for legged robots driven by gradient central pattern "
            "generators (GD-CPG, Zhang, Liu and Tan, Robotica 2024)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"gaitd {__version__}")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB")
    for name, module_name in VERBS.items():
        if only is None or name == only:
            importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # python-can logs its internal warnings (a socketcand TCP read that split a frame, a
    # bus option it ignores); with no handler anywhere, logging's last resort printed them
    # to stderr. The drivers report what matters to an operator themselves.
    can_log = logging.getLogger("can")
    if not can_log.handlers:
        can_log.addHandler(logging.NullHandler())
    verb = next((a for a in argv if not a.startswith("-")), None)
    try:
        if verb in VERBS:
            require_for_verb(verb)
        # ``--version`` alone needs no verb's parser, and so none of what the verbs import.
        only = verb if verb in VERBS else ("" if argv == ["--version"] else None)
        parser = build_parser(only)
        args = parser.parse_args(argv)
        if args.verb is None:
            parser.print_help()
            return 2
        exit_code: int = args.func(args)
    except MissingExtraError as err:
        print(f"gaitd: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:
        missing = missing_extra(err, f"gaitd {verb}")
        if missing is None:
            raise
        print(f"gaitd: {missing}", file=sys.stderr)
        return 2
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
