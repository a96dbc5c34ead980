"""DeadlineClock keeps absolute, phase-locked deadlines; LoopStats summarises them exactly."""

from __future__ import annotations

import importlib.util
import itertools
import math
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

import pytest

from firmware_host.clock import DeadlineClock, LoopStats, TickTiming

PERIOD_S = 0.01
PERIOD_NS = 10_000_000


def test_first_wait_starts_the_clock_without_sleeping() -> None:
    clock = DeadlineClock(PERIOD_S)
    before = time.monotonic_ns()
    first = clock.wait()
    assert first.index == 0
    assert first.lateness_ns == 0
    assert first.deadline_ns == first.wake_ns >= before
    assert first.dt_s == pytest.approx(PERIOD_S)
    assert first.skipped == 0
    assert time.monotonic_ns() - before < PERIOD_NS


def test_deadlines_stay_on_the_grid_and_never_wake_early() -> None:
    clock = DeadlineClock(PERIOD_S)
    ticks = [clock.wait() for _ in range(40)]
    t0 = ticks[0].deadline_ns
    for prev, tick in itertools.pairwise(ticks):
        assert tick.deadline_ns == t0 + tick.index * PERIOD_NS  # absolute: no drift
        assert tick.index == prev.index + 1 + tick.skipped
        assert tick.wake_ns >= tick.deadline_ns
        assert tick.lateness_ns == tick.wake_ns - tick.deadline_ns
        assert tick.dt_s == pytest.approx((tick.wake_ns - prev.wake_ns) / 1e9, abs=1e-12)
    assert ticks[-1].index >= 39
    assert clock.overruns == sum(1 for t in ticks if t.skipped)


def test_an_overrun_is_counted_and_skipped_keeping_phase() -> None:
    clock = DeadlineClock(PERIOD_S)
    clock.wait()
    before = clock.wait()
    time.sleep(2.5 * PERIOD_S)  # the tick's "work" runs past two deadlines
    called_ns = time.monotonic_ns()
    late = clock.wait()
    assert late.skipped >= 2
    assert late.index == before.index + 1 + late.skipped
    assert late.deadline_ns >= called_ns  # it waited for a deadline still ahead
    assert late.deadline_ns - called_ns <= PERIOD_NS
    assert (late.deadline_ns - before.deadline_ns) % PERIOD_NS == 0
    assert late.dt_s == pytest.approx((late.wake_ns - before.wake_ns) / 1e9, abs=1e-12)
    assert late.dt_s > 2.5 * PERIOD_S  # the controller sees the real elapsed time
    assert clock.overruns == 1
    assert clock.skipped == late.skipped


@pytest.fixture
def alarm() -> Iterator[list[int]]:
    fired: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        fired.append(time.monotonic_ns())

    previous = signal.signal(signal.SIGALRM, handler)
    yield fired
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, previous)


def test_a_signal_during_the_sleep_is_handled_at_once_and_the_deadline_kept(
    alarm: list[int],
) -> None:
    clock = DeadlineClock(0.3)
    clock.wait()
    signal.setitimer(signal.ITIMER_REAL, 0.05)
    tick = clock.wait()
    assert len(alarm) == 1
    assert alarm[0] < tick.deadline_ns  # handler ran mid-sleep, not after the wake
    assert tick.wake_ns >= tick.deadline_ns
    assert tick.skipped == 0


@pytest.mark.parametrize("period", [0, -0.01, math.nan, math.inf, 1e-12])
def test_a_bad_period_is_refused(period: float) -> None:
    with pytest.raises(ValueError, match="period_s must be a positive, finite"):
        DeadlineClock(period)
    with pytest.raises(ValueError, match="period_s"):
        LoopStats(period)


@pytest.mark.parametrize("period", ["0.01", True, None])
def test_a_period_that_is_not_a_number_is_refused(period: object) -> None:
    with pytest.raises(TypeError, match="period_s must be a number of seconds"):
        DeadlineClock(period)  # type: ignore[arg-type]


def test_a_bad_window_is_refused() -> None:
    with pytest.raises(ValueError, match="window_s"):
        LoopStats(PERIOD_S, window_s=0)


def _tick(index: int, lateness_us: int, skipped: int = 0, period_ns: int = 4_000_000) -> TickTiming:
    deadline = 1_000_000_000 + index * period_ns
    lateness = lateness_us * 1000
    return TickTiming(index, deadline, deadline + lateness, lateness, period_ns / 1e9, skipped)


def test_windows_close_every_second_with_exact_order_statistics() -> None:
    stats = LoopStats(0.004)  # 250 Hz: 250 ticks per 1 s window
    rng = random.Random(5)
    lateness = list(range(1, 251))
    rng.shuffle(lateness)
    opened = [stats.record(_tick(i, lateness[i]), work_ns=(i + 1) * 2000) for i in range(250)]
    assert not any(opened)
    assert stats.record(_tick(250, 7), work_ns=1000)  # the first deadline of second 2
    snap = stats.snapshot()
    assert snap.ticks == 250
    assert snap.overruns == snap.skipped == 0
    # nearest rank: p50 is the 125th of 1..250 µs, p99 the 248th
    assert (snap.lateness_p50_us, snap.lateness_p99_us, snap.lateness_max_us) == (125, 248, 250)
    assert (snap.work_p50_us, snap.work_p99_us, snap.work_max_us) == (250, 496, 500)


def test_overruns_and_skipped_deadlines_land_in_their_window() -> None:
    stats = LoopStats(0.004)  # window s holds deadlines 250·s … 250·s + 249
    stats.record(_tick(0, 100), work_ns=0)
    index = 1
    for second in range(3):
        for _ in range(second + 1):  # second s starts with s + 1 overruns of 2 deadlines
            index += 2
            stats.record(_tick(index, 100, skipped=2), work_ns=0)
            index += 1
        while index < 250 * (second + 1):
            stats.record(_tick(index, 100), work_ns=0)
            index += 1
    stats.record(_tick(index, 100), work_ns=0)
    snap = stats.snapshot()  # the third second
    assert (snap.overruns, snap.skipped) == (3, 6)
    assert snap.ticks == 250 - 3 * 2  # skipped deadlines are not ticks
    run = stats.summary()
    assert (run.overruns, run.skipped) == (1 + 2 + 3, 2 * (1 + 2 + 3))
    assert run.ticks == 3 * 250 - 2 * (1 + 2 + 3) + 1


def test_a_long_stall_opens_one_window_aligned_to_the_grid() -> None:
    stats = LoopStats(0.004)
    stats.record(_tick(0, 10), work_ns=0)
    assert stats.record(_tick(1000, 10, skipped=999), work_ns=0)  # 4 s later
    assert stats.snapshot().ticks == 1
    # the new window is the one holding deadline 1000 (4.0 s); it ends at 5.0 s
    assert not stats.record(_tick(1249, 10), work_ns=0)
    assert stats.record(_tick(1250, 10), work_ns=0)


def test_snapshot_before_the_first_window_closes_is_the_window_so_far() -> None:
    stats = LoopStats(0.004)
    assert stats.snapshot().ticks == 0
    assert stats.summary().ticks == 0
    for i in range(10):
        stats.record(_tick(i, 10 * (i + 1)), work_ns=5000)
    snap = stats.snapshot()
    assert snap.ticks == 10
    assert snap.lateness_max_us == 100
    assert snap.work_p50_us == 5


def test_the_run_summary_matches_the_exact_figures_within_one_microsecond() -> None:
    stats = LoopStats(0.002)  # 500 Hz
    rng = random.Random(11)
    values_ns = [int(rng.lognormvariate(math.log(80_000), 0.8)) for _ in range(3 * 500 + 17)]
    values_ns[700] = 75_000_000  # beyond the histogram: the max stays exact
    period_ns = 2_000_000
    for i, v in enumerate(values_ns):
        deadline = i * period_ns
        stats.record(TickTiming(i, deadline, deadline + v, v, 0.002, 0), work_ns=v // 2)
    run = stats.summary()
    ordered = sorted(values_ns)
    exact_p99 = ordered[math.ceil(0.99 * len(ordered)) - 1] / 1e3
    exact_p50 = ordered[math.ceil(0.50 * len(ordered)) - 1] / 1e3
    assert run.ticks == len(values_ns)
    assert exact_p99 <= run.lateness_p99_us <= exact_p99 + 1
    assert exact_p50 <= run.lateness_p50_us <= exact_p50 + 1
    assert run.lateness_max_us == 75_000
    assert run.work_max_us == 37_500


def test_clock_and_stats_together_account_for_every_deadline() -> None:
    window_ns = 100_000_000
    clock = DeadlineClock(0.005)
    stats = LoopStats(0.005, window_s=window_ns / 1e9)
    ticks = [clock.wait()]
    opened = [stats.record(ticks[0], work_ns=0)]
    while ticks[-1].wake_ns - ticks[0].wake_ns < 350_000_000:
        ticks.append(clock.wait())
        opened.append(stats.record(ticks[-1], time.monotonic_ns() - ticks[-1].wake_ns))
    windows = [(t.deadline_ns - ticks[0].deadline_ns) // window_ns for t in ticks]
    expected = [i > 0 and w != windows[i - 1] for i, w in enumerate(windows)]
    assert opened == expected
    run = stats.summary()
    assert run.ticks == len(ticks)
    assert run.ticks + run.skipped == ticks[-1].index + 1
    assert run.overruns == clock.overruns
    assert run.lateness_max_us >= run.lateness_p99_us >= run.lateness_p50_us >= 0


BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_loop_floor.py"


def test_the_floor_benchmark_runs_quick_and_prints_every_rate() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--quick"],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines() if line.startswith("bare")]
    assert [row[1] for row in rows] == ["100", "250", "500"]
    for row in rows:
        ticks, p50, p99, worst, overruns = (float(x) for x in row[2:7])
        assert ticks > 0
        assert 0 <= p50 <= p99 <= worst
        assert overruns >= 0


def test_the_floor_is_importable_for_the_service_benchmark() -> None:
    spec = importlib.util.spec_from_file_location("bench_loop_floor", BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    snap = bench.measure_floor(200.0, 0.2)
    assert snap.ticks + snap.skipped >= 40  # every deadline of 0.2 s at 200 Hz
    text = bench.table([("floor", 200.0, snap)])
    assert text.splitlines()[1].split()[:2] == ["floor", "200"]
