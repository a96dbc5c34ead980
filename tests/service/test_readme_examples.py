"""The README's commanding examples work as written against ``gaitd sim``'s default robot,
the hexapod (issue 14: ``gaitd cmd gait trot`` was refused there)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from simrun import tolerant_copy
from test_operator_e2e import RunningSim

pytestmark = pytest.mark.slow  # end-to-end: a simulated hexapod walks while it is commanded

README = Path(__file__).resolve().parents[2] / "README.md"


def _section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    return text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def _commands() -> list[list[str]]:
    block = _section("Commanding").split("```sh\n", 1)[1].split("```", 1)[0]
    lines = [line.split("#", 1)[0].strip() for line in block.splitlines()]
    return [shlex.split(line) for line in lines if line]


def _ack_pattern() -> str:
    """The README's example reply line, with its tick, mode and speed left open."""
    shown = re.findall(r"\n```\n(hexapod: ok .*?)\n```", _section("Commanding"))[0]
    return (re.escape(shown).replace("812", r"\d+").replace("mode\\ walk", r"mode\ \w+")
            .replace("speed\\ 0\\.8x", r"speed\ [\d.]+x"))


def _run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "firmware_host.cli", *argv, "--timeout", "10"],
                          capture_output=True, text=True, timeout=120, check=False)


def test_the_commanding_examples_work_on_the_default_robot(tmp_path: Path) -> None:
    commands = _commands()
    assert [c[:2] for c in commands] == [["gaitd", "list"], ["gaitd", "watch"]] + [
        ["gaitd", "cmd"]] * 3
    robot = RunningSim(tolerant_copy("hexapod", tmp_path), "hexapod")
    try:
        for command in commands:
            argv = [*command[1:], "--connect", robot.endpoint]
            if argv[0] == "watch":
                argv.append("--once")  # the live view runs until Ctrl-C
            done = _run(argv)
            assert done.returncode == 0, (command, done.stdout, done.stderr)
            if argv[0] == "cmd":
                assert re.fullmatch(_ack_pattern(), done.stdout.strip()), done.stdout
    finally:
        code, text = robot.stop()
    assert code == 0, text
