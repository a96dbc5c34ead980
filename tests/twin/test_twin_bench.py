"""The twin benchmark runs (``--quick``) and prints its tables: it cannot rot."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_twin.py"


def test_quick_benchmark_prints_its_tables() -> None:
    result = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                            text=True, check=False, timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for row in ("hexapod tripod, service body @500 Hz", "quadruped lock-step with controller",
                "hexapod tripod, run_episodes", "same batch, 2 threads",
                "full tuning estimate: (G + 1) × N = 71 × 30 episodes of 10 s"):
        assert row in out
    # No row of the batched runner may report a fall: the benchmark measures walking.
    falls = re.findall(r"run_episodes\s+\S+\s+\S+\s+\S+\s+\S+\s+(\d+)", out)
    assert falls == ["0", "0"]
