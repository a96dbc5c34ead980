"""The ``gaitd`` entry point answers ``--help`` and ``--version``."""

from __future__ import annotations

import subprocess
import sys

from cliprobe import modules_after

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


def test_a_verb_imports_only_what_it_runs_on() -> None:
    for argv in (["cmd", "--help"], ["sim", "--help"], ["run", "--help"], ["watch", "--help"],
                 ["--version"]):
        rc, _, imported = modules_after(argv)
        assert rc == 0 and imported == [], (argv, imported)


def test_a_missing_extra_is_named_with_its_install_command() -> None:
    rc, err, _ = modules_after(["bench", "paper", "--help"], blocked=("mujoco",))
    assert rc == 2
    assert "needs mujoco, which is not installed: pip install 'gaitd[sim]'" in err
    assert "Traceback" not in err
    rc, err, _ = modules_after(["plot", "--help"], blocked=("matplotlib",))
    assert rc == 2 and "pip install 'gaitd[plot]'" in err and "Traceback" not in err
    rc, err, _ = modules_after(["tune", "--help"], blocked=("mujoco", "matplotlib"))
    assert rc == 2 and "Traceback" not in err
    assert err.strip() == (
        "gaitd: gaitd tune needs mujoco and matplotlib, which are not installed: "
        "pip install 'gaitd[sim,plot]'")
    rc, err, _ = modules_after(["bench", "push", "--help"], blocked=("matplotlib",))
    assert rc == 2 and err.strip().endswith("needs matplotlib, which is not installed: "
                                            "pip install 'gaitd[plot]'")


def test_sim_without_the_twin_runs_kinematic_and_refuses_physics_clearly() -> None:
    rc, err, _ = modules_after(
        ["sim", "--physics", "--duration", "1", "--no-network"], blocked=("mujoco",)
    )
    assert rc == 2
    assert err.strip() == (
        "gaitd sim: gaitd sim --physics needs mujoco, which is not installed: "
        "pip install 'gaitd[sim]'"
    )
