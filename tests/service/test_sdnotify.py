"""sd_notify against a real AF_UNIX datagram socket, path and abstract namespace."""

from __future__ import annotations

import itertools
import math
import os
import random
import shutil
import socket
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from firmware_host.clock import DeadlineClock
from firmware_host.sdnotify import Notifier, Watchdog, watchdog_interval


@dataclass
class Receiver:
    """The systemd side: a bound datagram socket and the NOTIFY_SOCKET value naming it."""

    address: str
    sock: socket.socket

    def drain(self) -> list[bytes]:
        messages = []
        while True:
            try:
                messages.append(self.sock.recv(4096))
            except BlockingIOError:
                return messages


@pytest.fixture
def short_dir() -> Iterator[Path]:
    # AF_UNIX paths are limited to 107 bytes; pytest's tmp_path can be longer.
    path = Path(tempfile.mkdtemp(prefix="sdn", dir="/tmp"))
    yield path
    shutil.rmtree(path)


def _bind(address: str) -> Receiver:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_NONBLOCK)
    sock.bind(b"\0" + address[1:].encode() if address.startswith("@") else address)
    return Receiver(address, sock)


@pytest.fixture(params=["path", "abstract"])
def receiver(request: pytest.FixtureRequest, short_dir: Path) -> Iterator[Receiver]:
    if request.param == "path":
        address = str(short_dir / "notify")
    else:
        address = f"@gaitd-test-{os.getpid()}-{uuid.uuid4().hex[:12]}"
    rx = _bind(address)
    yield rx
    rx.sock.close()


def test_outside_systemd_every_call_is_a_no_op() -> None:
    with Notifier.from_environment({}) as notifier:
        assert not notifier.enabled
        assert notifier.watchdog_interval_s is None
        assert not notifier.ready("up")
        assert not notifier.status("walking")
        assert not notifier.watchdog()
        assert not notifier.stopping()
        assert notifier.error is None
        assert watchdog_interval({}) is None
        watchdog = Watchdog(notifier)
        assert not watchdog.enabled
        assert not any(watchdog.tick(k * 0.004) for k in range(10))
    assert not Notifier("").enabled


def test_messages_arrive_as_sd_notify_datagrams(receiver: Receiver) -> None:
    with Notifier.from_environment({"NOTIFY_SOCKET": receiver.address}) as notifier:
        assert notifier.enabled
        assert notifier.ready("hardware up")
        assert notifier.watchdog()
        assert notifier.status("walking: tripod\nspeed 0.1")
        assert notifier.stopping()
        assert notifier.error is None
    assert receiver.drain() == [
        b"READY=1\nSTATUS=hardware up",
        b"WATCHDOG=1",
        b"STATUS=walking: tripod speed 0.1",  # one field: a line break cannot add fields
        b"STOPPING=1",
    ]


def test_ready_then_pings_at_least_twice_per_watchdog_sec(receiver: Receiver) -> None:
    watchdog_sec = 2.0
    env = {
        "NOTIFY_SOCKET": receiver.address,
        "WATCHDOG_USEC": str(int(watchdog_sec * 1e6)),
        "WATCHDOG_PID": str(os.getpid()),
    }
    interval = watchdog_interval(env)
    assert interval is not None
    assert interval == pytest.approx(watchdog_sec / 3)
    rng = random.Random(3)
    period_ns = 4_000_000  # 250 Hz over 30 s of loop time, with lateness and overruns
    pings_ns: list[int] = []
    arrived: list[bytes] = []
    with Notifier.from_environment(env) as notifier:
        assert notifier.watchdog_interval_s == interval
        watchdog = Watchdog(notifier)
        assert notifier.ready("up")
        arrived += receiver.drain()
        k = 0
        first_wake = None
        while k * period_ns < 30e9:
            k += 1 + (rng.random() < 0.01) * rng.randrange(1, 20)
            wake = k * period_ns + int(rng.expovariate(1 / 200e3))
            first_wake = wake if first_wake is None else first_wake
            if watchdog.tick(wake / 1e9):
                pings_ns.append(wake)
                arrived += receiver.drain()
    assert arrived[0] == b"READY=1\nSTATUS=up"
    assert arrived[1:] == [b"WATCHDOG=1"] * len(pings_ns)
    gaps_s = [(b - a) / 1e9 for a, b in itertools.pairwise(pings_ns)]
    assert pings_ns[0] == first_wake  # the first tick pings at once
    assert max(gaps_s) <= watchdog_sec / 2  # ≥ 2 pings in every WatchdogSec
    assert min(gaps_s) >= interval  # and only when due, not every tick
    assert len(pings_ns) <= 30 / interval + 1


def test_pings_from_a_real_deadline_loop_keep_the_cadence(receiver: Receiver) -> None:
    watchdog_sec = 1.2
    env = {"NOTIFY_SOCKET": receiver.address, "WATCHDOG_USEC": str(int(watchdog_sec * 1e6))}
    arrivals: list[tuple[int, bytes]] = []
    with Notifier.from_environment(env) as notifier:
        watchdog = Watchdog(notifier)
        notifier.ready()
        clock = DeadlineClock(0.01)
        start = clock.wait()
        tick = start
        while tick.wake_ns - start.wake_ns < 1.5e9:
            watchdog.tick(tick.wake_ns / 1e9)
            arrivals += [(time.monotonic_ns(), m) for m in receiver.drain()]
            tick = clock.wait()
    assert arrivals[0][1] == b"READY=1"
    pings = [t for t, m in arrivals if m == b"WATCHDOG=1"]
    assert len(pings) >= 3
    assert max(b - a for a, b in itertools.pairwise(pings)) <= watchdog_sec / 2 * 1e9


def test_a_watchdog_meant_for_another_process_is_off(receiver: Receiver) -> None:
    env = {
        "NOTIFY_SOCKET": receiver.address,
        "WATCHDOG_USEC": "1000000",
        "WATCHDOG_PID": str(os.getpid() + 1),
    }
    assert watchdog_interval(env) is None
    assert watchdog_interval(env, pid=os.getpid() + 1) == pytest.approx(1 / 3)
    with Notifier.from_environment(env) as notifier:
        watchdog = Watchdog(notifier)
        assert notifier.ready()
        assert not watchdog.enabled
        assert not any(watchdog.tick(k * 0.1) for k in range(30))
    assert receiver.drain() == [b"READY=1"]


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"WATCHDOG_USEC": "abc"}, "WATCHDOG_USEC='abc' is not a positive integer"),
        ({"WATCHDOG_USEC": "0"}, "WATCHDOG_USEC='0' is not a positive integer"),
        ({"WATCHDOG_USEC": "-5"}, "WATCHDOG_USEC='-5' is not a positive integer"),
        ({"WATCHDOG_USEC": "1000", "WATCHDOG_PID": "x"}, "WATCHDOG_PID='x' is not a positive"),
    ],
)
def test_a_malformed_watchdog_environment_is_a_clear_error(
    env: dict[str, str], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        watchdog_interval(env)
    with pytest.raises(ValueError, match=message):
        Notifier.from_environment({"NOTIFY_SOCKET": "@gaitd-unused", **env})


@pytest.mark.parametrize("address", ["relative/notify", "vsock:2:1234"])
def test_an_unsupported_notify_socket_is_a_clear_error(address: str) -> None:
    with pytest.raises(ValueError, match="expected an absolute socket path or an @abstract"):
        Notifier(address)


@pytest.mark.parametrize("interval", [0.0, -1.0, math.nan])
def test_a_bad_watchdog_interval_is_refused(interval: float) -> None:
    with pytest.raises(ValueError, match="watchdog interval must be positive seconds"):
        Notifier("@gaitd-unused", interval)


def test_a_missing_listener_is_a_status_not_an_exception(short_dir: Path) -> None:
    address = str(short_dir / "notify")
    with Notifier(address) as notifier:
        assert not notifier.ready()
        assert isinstance(notifier.error, FileNotFoundError | ConnectionRefusedError)
        rx = _bind(address)  # systemd (re)appears at the same address
        try:
            assert notifier.watchdog()
            assert notifier.error is None
            assert rx.drain() == [b"WATCHDOG=1"]
        finally:
            rx.sock.close()


def test_a_full_socket_never_blocks_the_loop_and_the_ping_is_retried(
    receiver: Receiver,
) -> None:
    with Notifier(receiver.address, watchdog_interval_s=1.0) as notifier:
        watchdog = Watchdog(notifier)
        started = time.monotonic()
        sent = [notifier.status(f"filler {i}") for i in range(200)]
        assert time.monotonic() - started < 5.0  # a blocking send would hang here
        assert sent[0] and not sent[-1]
        assert isinstance(notifier.error, BlockingIOError)
        assert not watchdog.tick(100.000)  # due, but the queue is full
        receiver.drain()
        assert watchdog.tick(100.004)  # retried on the very next tick, not an interval later
        assert receiver.drain() == [b"WATCHDOG=1"]
        assert not watchdog.tick(100.008)


def test_close_is_idempotent_and_later_sends_are_no_ops(receiver: Receiver) -> None:
    notifier = Notifier(receiver.address)
    notifier.close()
    notifier.close()
    assert not notifier.enabled
    assert not notifier.ready()
    assert receiver.drain() == []
