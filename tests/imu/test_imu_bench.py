"""The IMU benchmark runs (quick) and keeps the row shape the combined benchmark imports."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_imu.py"


@pytest.mark.slow
def test_quick_run_prints_the_table() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert "median µs" in lines[0] and "p99/tick" in lines[0]
    assert len(lines) == 5
    assert any(line.startswith("witmotion parse") for line in lines)
    assert any(line.startswith("bno08x-rvc poll (pty)") for line in lines)


def test_imu_rows_shape() -> None:
    spec = importlib.util.spec_from_file_location("bench_imu", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rows = module.imu_rows(quick=True)
    assert [name.split(",")[0] for name, _, _ in rows] == [
        "witmotion parse",
        "witmotion poll (pty)",
        "bno08x-rvc parse",
        "bno08x-rvc poll (pty)",
    ]
    for _, median, p99 in rows:
        assert math.isfinite(median) and 0 < median <= p99
