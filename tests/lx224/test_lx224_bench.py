"""The LX-224HV benchmark runs (quick) and prints its table: it must not rot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_lx224.py"


def test_quick_run_prints_the_table() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"],
        capture_output=True,
        text=True,
        check=False,
        timeout=100,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert "limit Hz" in lines[1] and "lockstep" in lines[1] and "CPU/tick" in lines[1]
    rows = [line.split() for line in lines[3:9]]
    assert [(r[0], r[1]) for r in rows] == [
        (b, c) for b in ("1", "2", "3") for c in ("stream", "full")
    ]
    claimed = [float(r[2]) for r in rows]  # the driver's claims, from byte counts
    assert [round(c) for c in claimed] == [57, 23, 104, 46, 142, 68]
    assert lines[9].startswith("hot (warm-cache) driver CPU")
