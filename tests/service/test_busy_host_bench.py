"""The busy-host benchmark runs (quick) and prints its table: a row per robot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.exclusive]  # `gaitd sim` processes beside CPU hogs

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_busy_host.py"


def test_quick_run_prints_a_row_per_robot() -> None:
    result = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                            text=True, timeout=240, check=False)
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines()]
    for robot in ("hexapod", "quadruped"):
        row = next(r for r in rows if r[:1] == [robot])
        runs, clean = int(row[1]), int(row[2])
        assert runs == 1 and 0 <= clean <= runs
