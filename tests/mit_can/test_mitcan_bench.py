"""The CAN + IMU and the codec benchmarks still run (``--quick``); no number is asserted."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end: real processes, seconds of walking

ROOT = Path(__file__).resolve().parents[2]


def _quick(bench: str) -> str:
    """Run ``benchmarks/<bench> --quick``; what it printed, once it exited 0."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / bench), "--quick"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_bench_can_imu_quick_prints_its_table() -> None:
    out = _quick("bench_can_imu.py")
    for row in (
        "burst, CPU (collect + send)",
        "python-can virtual bus alone",
        "lock-step baseline, wall",
        "wire: one leg's burst, worst case",
    ):
        assert row in out
    assert "× burst" in out and "× target" in out
    assert "IMU" in out


def test_bench_codec_quick_prints_its_table() -> None:
    out = _quick("bench_codec.py")
    for row in (
        "MIT command encode (driver)",
        "MIT reply decode (driver)",
        "MIT command + reply (driver)",
        "LX MOVE_TIME_WRITE batch (driver)",
        "LX POS_READ reply decode",
    ):
        assert row in out
    assert "frames/s" in out and "/wire" in out
