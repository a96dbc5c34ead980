"""The recording benchmark runs (quick) and prints both of its tables."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_recording.py"


def test_quick_run_prints_the_tables() -> None:
    run = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                         text=True, timeout=240, check=False)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    for robot in ("hexapod", "quadruped"):
        for case in ("paced 250 Hz", "paced 500 Hz", "back to back"):
            row = next(line for line in lines if line.startswith(f"{robot} rec.tick, {case}"))
            median, p99 = (float(v) for v in row.split()[-4:-2])
            assert 0 < median <= p99
        sizes = [line.split() for line in lines if line.split()[:1] == [robot]
                 and len(line.split()) == 6]
        assert [float(r[3]) for r in sizes] == [250.0, 500.0]
        assert all(float(r[1]) > 0 and float(r[4]) > 0 for r in sizes)
    assert "bench_service.py" in lines[-1]
