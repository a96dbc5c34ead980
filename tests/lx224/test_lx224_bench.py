"""The LX-224HV benchmark runs (quick), prints its table, and sees no collision and no
missed reply: correctness of every row, not its timing (issue 11.12)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_lx224.py"


@pytest.mark.slow
def test_quick_run_prints_the_table_without_collisions_or_missed_replies() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"],
        capture_output=True,
        text=True,
        check=False,
        timeout=110,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    head = lines[1].split()
    assert head[:5] == ["buses", "cycle", "loop", "cycles/s", "sweeps/s"], lines[1]
    rows = [dict(zip(head, line.split(), strict=False)) for line in lines[3:15]]
    assert [(r["buses"], r["cycle"], r["loop"]) for r in rows] == [
        (b, c, loop)
        for b in ("1", "2", "3")
        for c in ("stream", "full")
        for loop in ("lockstep", "driver")
    ]
    # The wire ceilings come from byte counts: 18/9/6 servos per bus, 1 or all reads.
    assert [r["ceiling"] for r in rows[::2]] == ["59.4", "26.7", "110.8", "53.3", "155.7", "80.0"]
    for r in rows:
        assert r["coll"] == "0" and r["missed"] == "0", (r, result.stdout)
        assert (r["turn"] == "-") == (r["loop"] == "lockstep"), r
    assert lines[15].startswith("hot (warm-cache) driver CPU")
    transport = re.match(r"transport: pty round trip median (\d+) µs, p99 (\d+) µs; 1 bus full "
                         r"sweep attainable ([\d.]+) Hz = (\d+)% of the ceiling", lines[16])
    assert transport is not None, lines[16]
    median, p99, attainable, share = map(float, transport.groups())
    assert 0 < median <= p99 and 0 < attainable < 26.7 and 0 < share < 100
