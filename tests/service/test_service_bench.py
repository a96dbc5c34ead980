"""The service benchmark runs (quick) and prints a row per robot and rate beside the floor."""

from __future__ import annotations

import importlib.util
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
        ("bare loop", 2),  # at each robot's own rate
        ("hexapod sim", 1),
        ("quadruped sim", 1),
        ("hexapod +record", 1),
        ("quadruped +record", 1),
        ("hexapod +zenoh", 1),
        ("quadruped +zenoh", 1),
    ):
        assert sum(line.startswith(name) for line in out.splitlines()) == rows, out
    assert "work time" in out
    # Each robot ran at its own rate, which its buses carry.
    assert "hexapod 50 Hz: faults" in out and "quadruped 250 Hz: faults" in out, out
    assert "not run" not in out, out


def test_a_rate_the_buses_cannot_carry_is_not_run_and_the_bench_says_why() -> None:
    spec = importlib.util.spec_from_file_location("bench_service", BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)  # the benchmark is a script, not a package module
    carried = bench.carried
    run, skipped = carried("hexapod", (100.0, 250.0, 500.0))
    assert run == [100.0]
    assert len(skipped) == 2 and all("positions are not read" in s for s in skipped), skipped
    assert carried("quadruped", (100.0, 250.0, 500.0)) == ([100.0, 250.0, 500.0], [])
