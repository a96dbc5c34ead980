"""The tick clock: absolute deadlines on CLOCK_MONOTONIC (docs/design.md §2, "one tick").

Deadline k is ``t_k = t_0 + k·period``, with ``t_0`` the moment of the first
:meth:`DeadlineClock.wait`. The clock sleeps with ``clock_nanosleep(CLOCK_MONOTONIC,
TIMER_ABSTIME)`` until the deadline itself, so sleep error never accumulates. A tick whose
work ends after the next deadline is an *overrun*: the clock counts it, skips every deadline
that has already passed and waits for the first one still ahead, so the loop keeps its
phase. The controller is handed the real elapsed time (:attr:`TickTiming.dt_s`), never the
nominal period.

Why ctypes ``clock_nanosleep`` rather than ``time.sleep``: since Python 3.11 ``time.sleep``
is also an absolute ``clock_nanosleep``, but on a deadline it computes from its own clock
read, so a sleep "until t" built on it adds the gap between two clock reads. Measured on the
development VM (2 vCPU, loaded, 500 Hz, 1500 ticks, two runs each), lateness p50/p99:
clock_nanosleep 100/453 µs and 105/2893 µs, ``time.sleep(t - now)`` 113/4426 µs and
108/5994 µs.

:class:`LoopStats` keeps per-second statistics of lateness (wake time − deadline) and work
time (wake to end of the tick's work) with O(1) recording into preallocated arrays.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = (("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long))


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_clock_nanosleep = _libc.clock_nanosleep
_clock_nanosleep.argtypes = (
    ctypes.c_int,
    ctypes.c_int,
    ctypes.POINTER(_Timespec),
    ctypes.c_void_p,
)
_clock_nanosleep.restype = ctypes.c_int


def _checked_ns(name: str, seconds: float) -> int:
    if isinstance(seconds, bool) or not isinstance(seconds, int | float):
        raise TypeError(f"{name} must be a number of seconds, got {seconds!r}")
    if not math.isfinite(seconds) or seconds <= 0 or round(seconds * 1e9) < 1:
        raise ValueError(f"{name} must be a positive, finite number of seconds, got {seconds!r}")
    return round(seconds * 1e9)


@dataclass(frozen=True, slots=True)
class TickTiming:
    """When one tick ran, as returned by :meth:`DeadlineClock.wait`.

    Attributes:
        index: tick number k; its deadline is ``t_0 + k·period``. Skipped deadlines keep
            their numbers, so ``index`` jumps by ``1 + skipped`` after an overrun.
        deadline_ns: the deadline, CLOCK_MONOTONIC ns (same clock as ``time.monotonic_ns``).
        wake_ns: when the loop thread woke, CLOCK_MONOTONIC ns.
        lateness_ns: ``wake_ns − deadline_ns`` (≥ 0: an absolute sleep never wakes early).
        dt_s: real elapsed time since the previous tick's wake, s; the nominal period on
            the first tick.
        skipped: deadlines skipped because the previous tick overran (0 normally).
    """

    index: int
    deadline_ns: int
    wake_ns: int
    lateness_ns: int
    dt_s: float
    skipped: int

    @property
    def lateness_us(self) -> float:
        """Lateness in µs, as the ``/tick`` record carries it (docs/design.md §6)."""
        return self.lateness_ns / 1e3


class DeadlineClock:
    """Fixed-period tick clock with absolute deadlines; see the module docstring.

    Args:
        period_s: tick period, s (``1 / rate_hz``).
    """

    def __init__(self, period_s: float) -> None:
        self._period_ns = _checked_ns("period_s", period_s)
        self._t0_ns: int | None = None
        self._index = 0
        self._prev_wake_ns = 0
        self._overruns = 0
        self._skipped = 0
        self._ts = _Timespec()
        self._ts_ref = ctypes.byref(self._ts)

    @property
    def period_ns(self) -> int:
        """Tick period, ns."""
        return self._period_ns

    @property
    def overruns(self) -> int:
        """Ticks so far that found their next deadline already past."""
        return self._overruns

    @property
    def skipped(self) -> int:
        """Deadlines skipped so far because of overruns."""
        return self._skipped

    def wait(self, serve: Callable[[float], None] | None = None) -> TickTiming:
        """Sleep until the next deadline still ahead and return the new tick's timing.

        The first call starts the clock (``t_0`` = now) and returns tick 0 at once, so the
        time spent bringing hardware up before the loop is not counted as an overrun.
        ``serve(deadline_s)``, if given, is called first with the deadline in
        CLOCK_MONOTONIC seconds: it may block in ``select`` until then, answering devices
        (the half-duplex servo buses' read round trips), and must return by the deadline.
        """
        now = time.monotonic_ns()
        if self._t0_ns is None:
            self._t0_ns = now - self._index * self._period_ns
            self._prev_wake_ns = now
            return TickTiming(self._index, now, now, 0, self._period_ns / 1e9, 0)
        period = self._period_ns
        index = self._index + 1
        deadline = self._t0_ns + index * period
        skipped = 0
        if now > deadline:
            skipped = (now - deadline) // period + 1
            index += skipped
            deadline += skipped * period
            self._overruns += 1
            self._skipped += skipped
        if serve is not None:
            serve(deadline / 1e9)
        self._sleep_until(deadline)
        wake = time.monotonic_ns()
        dt_s = (wake - self._prev_wake_ns) / 1e9
        self._index = index
        self._prev_wake_ns = wake
        return TickTiming(index, deadline, wake, wake - deadline, dt_s, skipped)

    def restart(self) -> None:
        """Start the deadlines afresh at the next :meth:`wait`, which returns at once like
        the first: after a deliberate blocking step between ticks (arming the motors), which
        is neither an overrun nor time the controller should integrate over. Tick numbers
        and counters go on."""
        self._t0_ns = None

    def _sleep_until(self, deadline_ns: int) -> None:
        ts = self._ts
        ts.tv_sec, ts.tv_nsec = divmod(deadline_ns, 1_000_000_000)
        # clock_nanosleep returns the error number itself. On EINTR the retry passes
        # through the interpreter, so Python signal handlers (SIGTERM) run promptly.
        while True:
            err = _clock_nanosleep(time.CLOCK_MONOTONIC, _TIMER_ABSTIME, self._ts_ref, None)
            if err != errno.EINTR:
                break
        if err:
            raise OSError(err, f"clock_nanosleep failed: {errno.errorcode.get(err, err)}")


@dataclass(frozen=True, slots=True)
class LoopSnapshot:
    """Loop statistics over a window (or a whole run), for ``telemetry/loop``.

    Percentiles are nearest-rank. All times in µs.
    """

    ticks: int
    overruns: int
    skipped: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float
    work_p50_us: float
    work_p99_us: float
    work_max_us: float


def _nearest_rank(sorted_ns: np.ndarray, q: float) -> float:
    rank = max(1, math.ceil(q * len(sorted_ns)))
    return float(sorted_ns[rank - 1]) / 1e3


# Run-long histograms: 1 µs bins up to 50 ms, one overflow bin; the exact max is kept.
_HIST_BINS = 50_000


def _hist_rank_us(hist: np.ndarray, q: float, max_us: float) -> float:
    total = int(hist.sum())
    rank = max(1, math.ceil(q * total))
    b = int(np.searchsorted(np.cumsum(hist), rank))
    # Report the bin's upper edge (conservative), never beyond the exact maximum.
    return min(float(b + 1), max_us)


class LoopStats:
    """Per-window lateness and work-time statistics of the tick loop (docs/design.md §2 step 7).

    :meth:`record` costs two array stores per tick; once per window it sorts the window
    (≤ window/period + 1 values) and folds it into run-long 1 µs histograms.

    Args:
        period_s: tick period, s (sizes the preallocated arrays).
        window_s: statistics window, s (1 s for telemetry).
    """

    def __init__(self, period_s: float, window_s: float = 1.0) -> None:
        period_ns = _checked_ns("period_s", period_s)
        self._window_ns = _checked_ns("window_s", window_s)
        capacity = self._window_ns // period_ns + 2
        self._lateness = np.zeros(capacity, dtype=np.int64)
        self._work = np.zeros(capacity, dtype=np.int64)
        self._n = 0
        self._overruns = 0
        self._skipped = 0
        self._window_end_ns: int | None = None
        self._last: LoopSnapshot | None = None
        self._hist_lateness = np.zeros(_HIST_BINS + 1, dtype=np.int64)
        self._hist_work = np.zeros(_HIST_BINS + 1, dtype=np.int64)
        self._run_ticks = 0
        self._run_overruns = 0
        self._run_skipped = 0
        self._run_max_lateness_ns = 0
        self._run_max_work_ns = 0

    def record(self, timing: TickTiming, work_ns: int) -> bool:
        """Add one tick; return True when this tick opened a new window.

        Args:
            timing: the tick's timing from :meth:`DeadlineClock.wait`.
            work_ns: time from ``timing.wake_ns`` to the end of the tick's work, ns.

        When it returns True, :meth:`snapshot` holds the window that just closed.
        """
        end = self._window_end_ns
        opened = False
        if end is None:
            self._window_end_ns = timing.deadline_ns + self._window_ns
        elif timing.deadline_ns >= end or self._n == len(self._lateness):
            self._close_window()
            if timing.deadline_ns >= end:
                end += ((timing.deadline_ns - end) // self._window_ns + 1) * self._window_ns
            else:
                end = timing.deadline_ns + self._window_ns
            self._window_end_ns = end
            opened = True
        i = self._n
        self._lateness[i] = timing.lateness_ns
        self._work[i] = work_ns
        self._n = i + 1
        if timing.skipped:
            self._overruns += 1
            self._skipped += timing.skipped
        return opened

    def snapshot(self) -> LoopSnapshot:
        """The last complete window; before the first window closes, the window so far."""
        if self._last is not None:
            return self._last
        return self._window_snapshot()

    def summary(self) -> LoopSnapshot:
        """The whole run so far (closed windows and the current one), percentiles at 1 µs
        resolution (upper bin edge; lateness or work above 50 ms reports the exact max)."""
        n = self._n
        hist_l = self._hist_lateness.copy()
        hist_w = self._hist_work.copy()
        _add_to_histogram(hist_l, self._lateness[:n])
        _add_to_histogram(hist_w, self._work[:n])
        ticks = self._run_ticks + n
        if ticks == 0:
            return LoopSnapshot(0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        max_l = max(self._run_max_lateness_ns, int(self._lateness[:n].max(initial=0))) / 1e3
        max_w = max(self._run_max_work_ns, int(self._work[:n].max(initial=0))) / 1e3
        return LoopSnapshot(
            ticks=ticks,
            overruns=self._run_overruns + self._overruns,
            skipped=self._run_skipped + self._skipped,
            lateness_p50_us=_hist_rank_us(hist_l, 0.50, max_l),
            lateness_p99_us=_hist_rank_us(hist_l, 0.99, max_l),
            lateness_max_us=max_l,
            work_p50_us=_hist_rank_us(hist_w, 0.50, max_w),
            work_p99_us=_hist_rank_us(hist_w, 0.99, max_w),
            work_max_us=max_w,
        )

    def _window_snapshot(self) -> LoopSnapshot:
        n = self._n
        if n == 0:
            return LoopSnapshot(0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        lateness = np.sort(self._lateness[:n])
        work = np.sort(self._work[:n])
        return LoopSnapshot(
            ticks=n,
            overruns=self._overruns,
            skipped=self._skipped,
            lateness_p50_us=_nearest_rank(lateness, 0.50),
            lateness_p99_us=_nearest_rank(lateness, 0.99),
            lateness_max_us=float(lateness[-1]) / 1e3,
            work_p50_us=_nearest_rank(work, 0.50),
            work_p99_us=_nearest_rank(work, 0.99),
            work_max_us=float(work[-1]) / 1e3,
        )

    def _close_window(self) -> None:
        n = self._n
        self._last = self._window_snapshot()
        _add_to_histogram(self._hist_lateness, self._lateness[:n])
        _add_to_histogram(self._hist_work, self._work[:n])
        self._run_ticks += n
        self._run_overruns += self._overruns
        self._run_skipped += self._skipped
        self._run_max_lateness_ns = max(self._run_max_lateness_ns, int(self._lateness[:n].max()))
        self._run_max_work_ns = max(self._run_max_work_ns, int(self._work[:n].max()))
        self._n = 0
        self._overruns = 0
        self._skipped = 0


def _add_to_histogram(hist: np.ndarray, values_ns: np.ndarray) -> None:
    # In place: a fresh 400 kB array per window would be a fresh, page-faulting mmap.
    np.add.at(hist, np.clip(values_ns // 1000, 0, _HIST_BINS), 1)
