"""Suite-wide fixtures: every test must leave no thread, pty, socket or child behind, and a
test marked ``exclusive`` has the host to itself while the suite runs on several workers."""

from __future__ import annotations

import fcntl
import os
import sys

# As the gaitd command does (firmware_host/cli.py): one BLAS thread, set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import can
import pytest
from hypothesis import settings

from sim_stub.socketcand import SocketcandServer

# No per-example deadline: it is a timing assert, and on a shared 2-core machine any example
# can be descheduled for longer than hypothesis' default 200 ms.
settings.register_profile("gaitd", deadline=None)
settings.load_profile("gaitd")

_LEAK_GRACE_S = 2.0


def pytest_configure(config: pytest.Config) -> None:
    """Where PYTHONDONTWRITEBYTECODE forbids bytecode beside the sources (this machine and
    its CI set it), keep it in ``.pytest_cache/bytecode`` instead, for this process and
    the processes the tests start. Without it every worker rewrote every test module's
    asserts (7 s of CPU a worker) and every ``gaitd`` process and simulated world the
    tests start compiled the project again (0.35 s of CPU each)."""
    if not sys.dont_write_bytecode or sys.pycache_prefix is not None:
        return
    prefix = config.rootpath / ".pytest_cache" / "bytecode"
    try:
        prefix.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only checkout: compile every time, as asked
        return
    sys.pycache_prefix = os.environ["PYTHONPYCACHEPREFIX"] = str(prefix)
    sys.dont_write_bytecode = False
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker more than there are cores.

    The suite waits on real time (the end-to-end runs walk for seconds), so one worker
    per core leaves the cores idle: on 2 cores, 397-424 s on 2 workers with 1.2 cores
    busy on average, 291 s on 3. Three workers load the host enough that a pty's kernel
    worker is at times 60-136 ms late (``tests/lx224/test_lx224_turnaround.py``), so every
    test must hold up beside that."""
    return (os.cpu_count() or 1) + 1


@contextmanager
def _host_share(exclusive: bool) -> Iterator[None]:
    """Under pytest-xdist, hold the host shared with the other workers' tests, or with
    ``exclusive`` alone: a writer-preferring lock across the workers from two lock files.

    An exclusive test closes the gate (new tests wait there), then waits for the running
    tests to release the host. Without xdist the suite is one process and this is a no-op.
    """
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:
        yield
        return
    base = Path(tempfile.gettempdir()) / f"gaitd-pytest-{run}"
    with base.with_suffix(".gate").open("a") as gate, base.with_suffix(".host").open("a") as host:
        if exclusive:
            fcntl.flock(gate, fcntl.LOCK_EX)
            fcntl.flock(host, fcntl.LOCK_EX)
        else:
            fcntl.flock(gate, fcntl.LOCK_SH)
            fcntl.flock(host, fcntl.LOCK_SH)
            fcntl.flock(gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(host, fcntl.LOCK_UN)
            if exclusive:
                fcntl.flock(gate, fcntl.LOCK_UN)


class _HostShare:
    """The share of the host this worker holds, kept from one exclusive test to the next
    exclusive one: each fresh wait for the other workers' running tests to end left two
    workers idle for up to 9 s."""

    def __init__(self) -> None:
        self._stack = ExitStack()
        self._held = False

    def take(self, exclusive: bool) -> None:
        if not self._held:
            self._stack.enter_context(_host_share(exclusive))
            self._held = True

    def release(self) -> None:
        self._stack.close()
        self._held = False


_SHARE = _HostShare()


def _exclusive(item: pytest.Item | None) -> bool:
    return item is not None and item.get_closest_marker("exclusive") is not None


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Outermost around each test (its fixtures and pytest-timeout's clock inside): a test
    that loads the host on purpose, or times itself against a load it sets, waits for the
    host to itself instead of failing for the other workers' load (:class:`_HostShare`)."""
    _SHARE.take(_exclusive(item))
    try:
        yield
    finally:
        if not (_exclusive(item) and _exclusive(nextitem)):
            _SHARE.release()


def _tracked_fds() -> set[str]:
    """Open descriptors of this process that a test could leak: ptys, sockets, CAN."""
    tracked: set[str] = set()
    fd_dir = Path("/proc/self/fd")
    for entry in fd_dir.iterdir():
        try:
            target = str(entry.readlink())
        except OSError:
            continue
        if target.startswith(("/dev/pts/", "/dev/ptmx", "socket:")):
            tracked.add(f"{entry.name}->{target}")
    return tracked


def _children() -> set[int]:
    """Child processes, less multiprocessing's own resource tracker: it starts with the
    first spawned process and lives as long as the interpreter, by design."""
    pid = os.getpid()
    children: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "children").read_text()
        except OSError:
            continue
        children.update(int(p) for p in text.split())
    return {c for c in children if not _is_resource_tracker(c)}


def _is_resource_tracker(pid: int) -> bool:
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return b"resource_tracker" in cmdline


def _threads() -> set[threading.Thread]:
    return {t for t in threading.enumerate() if t.is_alive()}


@pytest.fixture(autouse=True)
def no_leaks(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a pty, socket, child process or Python thread behind."""
    if request.node.get_closest_marker("allow_leaks"):
        yield
        return
    fds, children, threads = _tracked_fds(), _children(), _threads()
    yield
    deadline = time.monotonic() + _LEAK_GRACE_S
    while True:
        new_fds = _tracked_fds() - fds
        new_children = _children() - children
        new_threads = _threads() - threads
        if not (new_fds or new_children or new_threads) or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    leaks = []
    if new_fds:
        leaks.append(f"descriptors {sorted(new_fds)}")
    if new_children:
        leaks.append(f"child processes {sorted(new_children)}")
    if new_threads:
        leaks.append(f"threads {sorted(t.name for t in new_threads)}")
    if leaks:
        pytest.fail("test left behind: " + "; ".join(leaks), pytrace=False)




@pytest.fixture
def socketcand_leg0() -> Iterator[tuple[SocketcandServer, can.BusABC]]:
    """A socketcand server on 127.0.0.1 offering ``leg0``, and that bus's device side."""
    server = SocketcandServer(["leg0"])
    server.start()
    yield server, server.bus("leg0")
    server.close()
