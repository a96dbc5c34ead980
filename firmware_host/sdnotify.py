"""sd_notify without libsystemd (sd_notify(3), sd_watchdog_enabled(3); docs/ref/runtime.md §3.1).

The protocol is one ``AF_UNIX``/``SOCK_DGRAM`` datagram per message, newline-separated
``KEY=value`` fields, sent to the address in ``$NOTIFY_SOCKET``: an absolute path, or a name
in the abstract namespace when it starts with ``@``. systemd documents the protocol as
stable and meant to be re-implemented. Messages gaitd sends:

* ``READY=1`` once the hardware is up (``Type=notify`` units count as started then);
* ``WATCHDOG=1`` from the control loop itself, so a stalled loop trips ``WatchdogSec=``;
* ``STATUS=...`` a one-line status shown by ``systemctl status``;
* ``STOPPING=1`` when shutdown begins.

Outside systemd (no ``$NOTIFY_SOCKET``) every call is a no-op that returns False. Sending
never blocks and never raises: the socket is non-blocking and a failed send (systemd busy or
gone) is returned as False with the error kept in :attr:`Notifier.error`, a status value for
the loop to report.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping
from types import TracebackType


def _parse_address(value: str) -> str | bytes:
    if value.startswith("@"):
        return b"\0" + os.fsencode(value[1:])
    if value.startswith("/"):
        return value
    raise ValueError(
        f"NOTIFY_SOCKET={value!r} is not supported: expected an absolute socket path "
        "or an @abstract name"
    )


class Notifier:
    """Sender of sd_notify messages to one notification socket.

    Args:
        address: the ``$NOTIFY_SOCKET`` value (``/path`` or ``@abstract``), or None (or
            empty) when not running under systemd.
        watchdog_interval_s: seconds between ``WATCHDOG=1`` pings (see
            :func:`watchdog_interval`), or None when systemd expects none.

    Raises:
        ValueError: ``address`` is neither an absolute path nor an ``@`` name, or the
            interval is not positive.
    """

    def __init__(self, address: str | None, watchdog_interval_s: float | None = None) -> None:
        if watchdog_interval_s is not None and not watchdog_interval_s > 0:
            raise ValueError(
                f"watchdog interval must be positive seconds, got {watchdog_interval_s!r}"
            )
        self._address = _parse_address(address) if address else None
        self._sock: socket.socket | None = None
        if self._address is not None:
            self._sock = socket.socket(
                socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC | socket.SOCK_NONBLOCK
            )
        self.watchdog_interval_s = watchdog_interval_s
        self.error: OSError | None = None

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] = os.environ) -> Notifier:
        """The notifier systemd set up for this process: ``$NOTIFY_SOCKET`` and the
        watchdog of :func:`watchdog_interval`; a no-op one outside systemd.

        Raises:
            ValueError: a malformed ``$NOTIFY_SOCKET``, ``$WATCHDOG_USEC`` or ``$WATCHDOG_PID``.
        """
        return cls(environ.get("NOTIFY_SOCKET"), watchdog_interval(environ))

    @property
    def enabled(self) -> bool:
        """True when there is a notification socket to send to."""
        return self._sock is not None

    def ready(self, status: str | None = None) -> bool:
        """Send ``READY=1`` (and ``STATUS=`` if given); True if the datagram was sent."""
        return self._send("READY=1", status)

    def status(self, text: str) -> bool:
        """Send ``STATUS=text``; line breaks in ``text`` become spaces (one field, one line)."""
        return self._send(None, text)

    def watchdog(self) -> bool:
        """Send ``WATCHDOG=1``; call through :class:`Watchdog` from the control loop."""
        return self._send("WATCHDOG=1", None)

    def stopping(self, status: str | None = None) -> bool:
        """Send ``STOPPING=1`` (and ``STATUS=`` if given) as shutdown begins."""
        return self._send("STOPPING=1", status)

    def close(self) -> None:
        """Close the socket; later sends are no-ops. Safe to call twice."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> Notifier:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _send(self, field: str | None, status: str | None) -> bool:
        if self._sock is None or self._address is None:
            return False
        fields = [field] if field is not None else []
        if status is not None:
            fields.append("STATUS=" + " ".join(status.splitlines()))
        try:
            self._sock.sendto("\n".join(fields).encode(), self._address)
        except OSError as err:
            self.error = err
            return False
        self.error = None
        return True


def watchdog_interval(
    environ: Mapping[str, str] = os.environ, pid: int | None = None
) -> float | None:
    """Seconds between ``WATCHDOG=1`` pings, or None when systemd expects none.

    Follows sd_watchdog_enabled(3): the watchdog is on when ``$WATCHDOG_USEC`` is set and
    ``$WATCHDOG_PID`` is unset or equals ``pid`` (default: this process). The interval is a
    third of ``WatchdogSec``: a ping goes out on the first tick after the interval, so gaps
    between pings reach interval + one tick + lateness, and a third keeps them under the
    half of ``WatchdogSec`` that "at least twice per WatchdogSec" allows.

    Args:
        environ: the environment to read (``os.environ`` by default).
        pid: the process that must ping, default ``os.getpid()``.

    Raises:
        ValueError: ``$WATCHDOG_USEC`` or ``$WATCHDOG_PID`` is not a positive integer.
    """
    usec_text = environ.get("WATCHDOG_USEC")
    if usec_text is None:
        return None
    usec = _positive_int("WATCHDOG_USEC", usec_text)
    pid_text = environ.get("WATCHDOG_PID")
    if pid_text is not None:
        owner = _positive_int("WATCHDOG_PID", pid_text)
        if owner != (os.getpid() if pid is None else pid):
            return None
    return usec / 1e6 / 3


def _positive_int(name: str, text: str) -> int:
    try:
        value = int(text, 10)
    except ValueError:
        value = 0
    if value <= 0:
        raise ValueError(f"{name}={text!r} is not a positive integer")
    return value


class Watchdog:
    """Sends ``WATCHDOG=1`` from the control loop, only when a ping is due.

    Args:
        notifier: where to send; its ``watchdog_interval_s`` sets the cadence (None: the
            watchdog is off and :meth:`tick` never sends).
    """

    def __init__(self, notifier: Notifier) -> None:
        self._notifier = notifier
        self._interval_s = notifier.watchdog_interval_s
        self._last_s: float | None = None

    @property
    def enabled(self) -> bool:
        """True when pings are expected and there is a socket to send them to."""
        return self._interval_s is not None and self._notifier.enabled

    def tick(self, now_s: float) -> bool:
        """Call once per tick with the tick's wake time (CLOCK_MONOTONIC, s); True if a
        ping was sent. The first call pings; a failed send is retried on the next tick."""
        if self._interval_s is None:
            return False
        last = self._last_s
        if last is not None and now_s - last < self._interval_s:
            return False
        if not self._notifier.watchdog():
            return False
        self._last_s = now_s
        return True
