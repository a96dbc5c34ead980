"""The command-latency benchmark runs (quick) and prints both of its rows."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_command_latency.py"


def test_quick_run_prints_latency_to_the_first_burst_and_to_the_ack() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("command latency, quadruped sim at 250 Hz, 30 commands")
    assert any(line.startswith("send → first CAN burst with it") for line in lines)
    assert any(line.startswith("send → ACK at the operator") for line in lines)
