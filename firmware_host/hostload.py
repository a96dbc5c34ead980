"""Is a silent device the host's fault? Loop lateness, starved device processes, CPU pressure.

A joint that stops answering trips the e-stop after the configured silence, whatever the
cause (issue 11 item 3: real faults still trip in time). This module only decides what
the fault says: "host too busy" when the host, not the device, is the likelier culprit.

The evidence, each over the silence window (the span the device was quiet):

* **loop lateness** — the control loop's worst wake-up lateness. A loop that woke half
  the window late could not have asked the device, nor heard it, in time.
* **device CPU wait** — for devices that are processes on this host (``gaitd sim``'s
  simulated robot): the share of the window the most-delayed of their threads spent
  runnable but waiting for a CPU (``/proc/PID/task/TID/schedstat``, run-queue delay). A
  starved device waits most of the window; a stopped, killed or faulty one waits for
  nothing. The kernel adds a wait to run-queue delay only when it ends, so the wait still
  under way is added: the time since the last reading at which the thread had run, if it
  is runnable and has not run since.
* **tty transfer wait** — the same for the kernel's unbound workqueue workers
  (``kworker/u*``). Bytes written to a pty, or arriving from a USB serial adapter, reach
  the reader only once such a worker has run, and it runs at normal priority whatever the
  priority of the two ends: with the suite on three workers of two cores, a pty between
  two SCHED_FIFO processes was up to 136 ms late, and ``gaitd sim`` blamed three servos
  for 0.207 s of silence that no device thread had waited through. Under such load the
  kernel starts new workers every few minutes; one that is first listed after the
  window's first reading started within the window, so all of its wait counts.
* **CPU pressure** — ``/proc/pressure/cpu`` "some": the share of the window in which
  some task waited for a CPU. It is host-wide, so it is high on any oversubscribed
  machine, the device's fault or not (on the 2-core machine shared by seven test runs it
  read ≥ 0.94 in every 100 ms window): it decides only when the devices' own wait cannot
  be measured (hardware reached through a bridge or driver on the host that may be the
  starved one); otherwise it is reported beside the rest.

:func:`host_too_busy` is the pure decision, :class:`HostLoad` gathers the numbers.
"""

from __future__ import annotations

import contextlib
import os
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

PRESSURE_PATH = "/proc/pressure/cpu"
KERNEL_THREADS_PATH = "/proc/2/task/2/children"  # kthreadd's: every kernel thread
LATE_SHARE = 0.5  # loop lateness, as a share of the window, that excuses the device
WAIT_SHARE = 0.5  # a device thread's CPU wait, as a share of the window, likewise
PRESSURE_SHARE = 0.5  # PSI "some", as a share of the window, likewise (devices unmeasured)
_READINGS_PER_WINDOW = 4  # PSI and schedstat are read this often per silence window


@dataclass(frozen=True)
class HostEvidence:
    """What the host did during a device's silence of ``window_s`` seconds.

    ``loop_lateness_s``: worst wake-up lateness of the control loop [s];
    ``device_wait``: share of the window the most-delayed device thread waited for a CPU
    (None: no device processes on this host, or unreadable);
    ``cpu_pressure``: share of the window some task on the host waited for a CPU (PSI
    "some"; None where the kernel has no PSI);
    ``transfer_wait``: share of the window the most-delayed kernel worker that carries
    tty bytes waited for a CPU (None: unreadable).
    """

    window_s: float
    loop_lateness_s: float
    device_wait: float | None = None
    cpu_pressure: float | None = None
    transfer_wait: float | None = None


def host_too_busy(evidence: HostEvidence) -> bool:
    """True when a device silence is better explained by the host than by the device
    (module docstring): the loop woke at least :data:`LATE_SHARE` of the window late, or
    a device thread or a kernel worker carrying tty bytes waited at least
    :data:`WAIT_SHARE` of it for a CPU, or — only when the devices' wait is unknown —
    some task waited :data:`PRESSURE_SHARE` of it."""
    if not evidence.window_s > 0:
        raise ValueError(f"window_s must be positive, got {evidence.window_s!r}")
    if evidence.loop_lateness_s >= LATE_SHARE * evidence.window_s:
        return True
    if evidence.transfer_wait is not None and evidence.transfer_wait >= WAIT_SHARE:
        return True
    if evidence.device_wait is not None:
        return evidence.device_wait >= WAIT_SHARE
    return evidence.cpu_pressure is not None and evidence.cpu_pressure >= PRESSURE_SHARE


def describe(evidence: HostEvidence) -> str:
    """The evidence in words, e.g. ``loop up to 2.0 ms late, a device thread waited 81% of
    the time for a CPU, CPU pressure 97%``."""
    parts = [f"loop up to {evidence.loop_lateness_s * 1e3:.1f} ms late"]
    if evidence.device_wait is not None:
        parts.append(f"a device thread waited {evidence.device_wait:.0%} of the time for a CPU")
    if evidence.transfer_wait is not None:
        parts.append(
            f"a kernel worker carrying tty bytes waited {evidence.transfer_wait:.0%} of the time"
        )
    if evidence.cpu_pressure is not None:
        parts.append(f"CPU pressure {evidence.cpu_pressure:.0%}")
    return ", ".join(parts)


@dataclass(frozen=True)
class _Thread:
    ran_ns: int  # on a CPU so far
    waited_ns: int  # runnable but waiting for a CPU, so far (each wait added when it ends)
    runnable: bool  # state R at the reading


@dataclass(frozen=True)
class _Reading:
    t: float  # monotonic s
    stall_us: int | None  # PSI "some" total [µs]
    threads: dict[int, _Thread]  # device thread id -> its CPU time so far
    workers: dict[int, _Thread]  # kernel worker id -> likewise


class HostLoad:
    """Gathers :class:`HostEvidence` for the last ``window_s`` seconds.

    :meth:`sample` is called once per tick: it keeps the tick's lateness and, a few times
    per window, reads PSI and the device threads' and kernel workers' schedstat (a
    ``pread`` each on files held open, and one of kthreadd's children for new workers:
    microseconds). ``device_pids``: processes on this host that simulate the devices;
    their threads are listed once, here, so create this after they started.
    """

    def __init__(
        self,
        window_s: float,
        device_pids: Sequence[int] = (),
        pressure_path: str = PRESSURE_PATH,
    ) -> None:
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s!r}")
        self.window_s = window_s
        self._every_s = window_s / _READINGS_PER_WINDOW
        self._pressure_fd = _open_or_none(pressure_path)
        self._thread_fds: dict[int, tuple[int, int]] = {}  # tid -> schedstat, stat
        for pid in device_pids:
            with contextlib.suppress(OSError):
                for task in Path(f"/proc/{pid}/task").iterdir():
                    fds = _open_thread(task)
                    if fds is not None:
                        self._thread_fds[int(task.name)] = fds
        self._kernel_threads_fd = _open_or_none(KERNEL_THREADS_PATH)
        self._worker_fds: dict[int, tuple[int, int]] = {}  # kworker/u* pid -> schedstat, stat
        self._kernel_pids: set[int] = set()  # kthreadd's children already looked at
        self._lateness: deque[tuple[float, float]] = deque()
        self._readings: deque[_Reading] = deque()

    def sample(self, now: float, lateness_s: float) -> None:
        """Note one tick woken at ``now`` (monotonic s), ``lateness_s`` late."""
        self._lateness.append((now, lateness_s))
        keep_from = now - 2 * self.window_s
        while self._lateness[0][0] < keep_from:
            self._lateness.popleft()
        if not self._readings or now - self._readings[-1].t >= self._every_s:
            self._readings.append(self._read(now))
            while len(self._readings) > 2 and self._readings[1].t <= now - self.window_s:
                self._readings.popleft()

    def evidence(self, now: float) -> HostEvidence:
        """The host's record over the last window (from the newest reading at least a
        window old, or the oldest there is) up to ``now``."""
        latest = self._read(now)
        base = next(
            (r for r in reversed(self._readings) if r.t <= now - self.window_s),
            self._readings[0] if self._readings else latest,
        )
        span = latest.t - base.t
        lateness = max((late for t, late in self._lateness if t >= base.t), default=0.0)
        pressure = wait = None
        if span > 0 and latest.stall_us is not None and base.stall_us is not None:
            pressure = (latest.stall_us - base.stall_us) / 1e6 / span
        readings = [base, *(r for r in self._readings if r.t > base.t), latest]
        if span > 0 and self._thread_fds:
            wait = _most_waited([r.t for r in readings], [r.threads for r in readings])
        transfer = None
        if span > 0 and self._kernel_threads_fd is not None:
            transfer = _most_waited(
                [r.t for r in readings], [r.workers for r in readings], born_within=True
            )
        return HostEvidence(self.window_s, lateness, wait, pressure, transfer)

    def close(self) -> None:
        fds = [fd for fds in (self._thread_fds, self._worker_fds) for p in fds.values() for fd in p]
        fds += [fd for fd in (self._pressure_fd, self._kernel_threads_fd) if fd is not None]
        for fd in fds:
            os.close(fd)
        self._pressure_fd = self._kernel_threads_fd = None
        self._thread_fds.clear()
        self._worker_fds.clear()

    def _read(self, now: float) -> _Reading:
        stall = None
        if self._pressure_fd is not None:
            with contextlib.suppress(OSError, ValueError, IndexError):
                first = os.pread(self._pressure_fd, 256, 0).split(b"\n", 1)[0]
                stall = int(first.rsplit(b"total=", 1)[1])
        self._find_workers()
        threads, workers = _read_threads(self._thread_fds), _read_threads(self._worker_fds)
        return _Reading(now, stall, threads, workers)

    def _find_workers(self) -> None:
        """Follow the kernel's unbound workers as they come and go: kernel threads are
        kthreadd's children; a new one is looked at once, by name."""
        if self._kernel_threads_fd is None:
            return
        try:
            pids = {int(p) for p in os.pread(self._kernel_threads_fd, 1 << 16, 0).split()}
        except (OSError, ValueError):
            return
        for pid in pids - self._kernel_pids:
            try:
                name = Path(f"/proc/{pid}/comm").read_bytes()
            except OSError:
                continue
            fds = _open_thread(Path(f"/proc/{pid}")) if name.startswith(b"kworker/u") else None
            if fds is not None:
                self._worker_fds[pid] = fds
        for pid in self._kernel_pids - pids:
            for fd in self._worker_fds.pop(pid, ()):
                os.close(fd)
        self._kernel_pids = pids


def _read_threads(fds: dict[int, tuple[int, int]]) -> dict[int, _Thread]:
    threads = {}
    for tid, (schedstat, stat) in fds.items():
        with contextlib.suppress(OSError, ValueError, IndexError):
            ran, waited = os.pread(schedstat, 128, 0).split()[:2]
            state = os.pread(stat, 512, 0).rsplit(b")", 1)[1].split()[0]
            threads[tid] = _Thread(int(ran), int(waited), state == b"R")
    return threads


def _most_waited(
    times: Sequence[float], readings: Sequence[dict[int, _Thread]], born_within: bool = False
) -> float:
    """The largest :func:`_wait_share` among the threads of the first reading; with
    ``born_within`` also among those that appear later, which started within the span
    (kernel workers: every reading lists all of them)."""
    tids = set().union(*readings) if born_within else readings[0].keys()
    return max((_wait_share(tid, times, readings) for tid in tids), default=0.0)


_UNBORN = _Thread(0, 0, False)


def _wait_share(tid: int, times: Sequence[float], readings: Sequence[dict[int, _Thread]]) -> float:
    """Share of the span of ``readings`` (taken at ``times``) that thread ``tid`` waited
    for a CPU: the waits the kernel booked, plus the one under way (module docstring). A
    thread that is gone (a killed device) waited for nothing; one missing from the first
    reading is counted from zero."""
    first, last = readings[0].get(tid, _UNBORN), readings[-1].get(tid)
    span = times[-1] - times[0]
    if last is None:
        return 0.0
    booked = (last.waited_ns - first.waited_ns) / 1e9
    under_way = 0.0
    for k in range(len(readings) - 1, 0, -1):
        b, a = readings[k - 1].get(tid), readings[k].get(tid)
        if b is None or a is None or not a.runnable or a.ran_ns != b.ran_ns:
            break
        under_way += times[k] - times[k - 1]
    return min(1.0, (booked + under_way) / span)


def _open_thread(task: Path) -> tuple[int, int] | None:
    """Descriptors of a thread's ``schedstat`` and ``stat``, or None (both or neither)."""
    schedstat = _open_or_none(str(task / "schedstat"))
    stat = _open_or_none(str(task / "stat"))
    if schedstat is not None and stat is not None:
        return schedstat, stat
    for fd in (schedstat, stat):
        if fd is not None:
            os.close(fd)
    return None


def _open_or_none(path: str) -> int | None:
    try:
        return os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
