"""The controller benchmark runs (``--quick``) and prints its table: it cannot rot."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_controller.py"


def test_quick_benchmark_prints_its_table() -> None:
    result = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                            text=True, check=False, timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for row in ("quadruped walk, 8 driven joints, B=1", "hexapod tripod, 18 joints, B=1",
                "hexapod tripod, B=30, per individual", "400 GD-CPG steps, exact",
                "400 steps, explicit Euler baseline", "cost per step, Euler / exact"):
        assert row in out
    # Accuracy is a property, not a timing: the exact network matches the reference.
    errors = re.search(r"exact ([0-9.e+-]+), Euler ([0-9.e+-]+)", out)
    assert errors is not None
    assert float(errors.group(1)) < 1e-8 < float(errors.group(2))
