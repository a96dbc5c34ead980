"""The service benchmark runs (quick) and prints a row per robot and rate beside the floor."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_service.py"


@pytest.mark.timeout(600)  # six short service runs, each with its simulator process
def test_quick_run_prints_floor_and_service_rows() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"],
        capture_output=True,
        text=True,
        check=False,
        timeout=550,
    )
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for name, rows in (
        ("bare loop", 1),
        ("hexapod sim", 1),
        ("quadruped sim", 1),
        ("hexapod +record", 1),
        ("quadruped +record", 1),
        ("hexapod +zenoh", 1),
        ("quadruped +zenoh", 1),
    ):
        assert sum(line.startswith(name) for line in out.splitlines()) == rows, out
    assert "work time" in out
