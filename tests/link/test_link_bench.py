"""``benchmarks/bench_link.py --quick`` runs and prints its table (figures are not asserted)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_link.py"


def test_quick_run_prints_the_table() -> None:
    result = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[0].split()[-6:] == ["unit", "median", "p99", "mean", "target", "ratio"]
    names = [line[:38].strip() for line in lines[1:-1]]
    assert names == [
        "cmd round trip, loop 250 Hz", "cmd round trip, loop 2000 Hz",
        "publish stage CPU, telemetry on", "publish stage CPU, telemetry off",
        "publish stage wall, telemetry on", "publish stage wall, telemetry off",
        "loop lateness, telemetry on", "loop lateness, telemetry off",
        "telemetry added per tick (CPU mean)",
    ]
