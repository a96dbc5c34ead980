"""The ``gaitd`` entry point answers ``--help`` and ``--version``."""

from __future__ import annotations

import subprocess
import sys

from firmware_host import __version__
from firmware_host.cli import build_parser


def test_version_is_printed_and_exits_zero() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli", "--version"],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 0
    assert result.stdout.strip() == f"gaitd {__version__}"


def test_every_verb_has_help() -> None:
    parser = build_parser()
    verbs = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert verbs, "no verbs registered"
    for name, sub in verbs.items():
        text = sub.format_help()
        assert sub.description or sub.format_usage(), name
        assert "usage:" in text


def test_no_verb_prints_help_and_fails() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "firmware_host.cli"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 2
    assert "VERB" in result.stdout
