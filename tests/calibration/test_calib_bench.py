"""The tuning benchmark runs (``--quick``) and prints its table: it cannot rot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_tuning.py"


def test_quick_tuning_benchmark_prints_its_table() -> None:
    result = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                            text=True, check=False, timeout=240)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "G = 2, N = 6, 1 s episodes, 18 episodes (18 robot-seconds)" in out
    for row in ("wall per generation [s]", "wall, whole run [s]", "robot-seconds per wall second",
                "fitness (Eq. 18, m/s): initial population best", "best gains: kp = "):
        assert row in out
    # Robust tuning's executors (issue 15): the three agree bit for bit.
    for executor in ("local (in-process batch)", "ray, 1 worker", "ray, 2 workers"):
        line = next(x for x in out.splitlines() if x.startswith(executor))
        assert line.split()[-1] == "yes", line
    for row in ("Ray overhead per task [ms]", "projection from", "1 x 8-core", "8 x 8-core"):
        assert row in out
