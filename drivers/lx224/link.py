"""Blocking request/reply access to one LX bus, for bring-up tools — never the control loop.

One transaction at a time (docs/ref/lx224hv.md §5: reads are strictly one round trip): send a
request, wait up to a timeout for its reply. An echoing adapter is handled by the Length
filter of ``protocol.decode_reply``. A reply that arrives garbled (checksum errors or
noise and no valid reply) is reported as such: on a bus that is otherwise fine it means
two servos answered at once, i.e. share an ID (docs/ref/lx224hv.md §3).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from types import TracebackType

from drivers.errors import DeviceInitError, DeviceTimeoutError
from drivers.lx224.port import Transport, open_port
from drivers.lx224.protocol import LxCommand, decode_reply, encode_request
from drivers.lx224.wire import BROADCAST_ID, parse_frames

DEFAULT_TIMEOUT_S = 0.02  # PyLX-16A's figure after its "timeout issue" fix (docs/ref/lx224hv.md §3)


@dataclass(frozen=True)
class Answer:
    """The outcome of one read: ``values`` of the reply (None if none came), and whether
    garbage arrived instead (``garbled``). ``servo_id`` is who answered."""

    servo_id: int
    values: tuple[int, ...] | None
    garbled: bool


class LX224Link:
    """A serial port for one-at-a-time transactions with LX servos.

    ``url`` a device path or pyserial URL, ``baud`` [bit/s], ``timeout`` [s] per reply.
    DeviceNotAvailableError when the port cannot be opened.
    """

    def __init__(self, url: str, *, baud: int = 115200, timeout: float = DEFAULT_TIMEOUT_S):
        if timeout <= 0:
            raise ValueError(f"reply timeout must be > 0 s, not {timeout}")
        self.url = url
        self.timeout = timeout
        self._port = Transport(open_port(url, baud))

    def send(self, servo_id: int, command: LxCommand, *values: int) -> None:
        """Transmit a request that gets no reply (a write)."""
        self._port.write(encode_request(servo_id, command, *values))

    def transact(self, servo_id: int, command: LxCommand, timeout: float | None = None) -> Answer:
        """Send a read and wait for its reply (``timeout`` [s], default the link's)."""
        self._port.discard_input()
        self._port.write(encode_request(servo_id, command))
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        received = bytearray()
        garbage = False
        while time.monotonic() < deadline:
            chunk = self._port.read()
            if not chunk:
                time.sleep(0.0005)
                continue
            received += chunk
            result = parse_frames(received)
            del received[: result.consumed]
            garbage = garbage or result.checksum_errors > 0 or result.discarded > 0
            for frame in result.frames:
                msg = decode_reply(frame)
                if msg is None or msg.command is not command:
                    continue
                if servo_id in (BROADCAST_ID, msg.servo_id):
                    return Answer(msg.servo_id, msg.values, garbage)
        return Answer(servo_id, None, garbage or bool(received))

    def ask(
        self, servo_id: int, command: LxCommand, timeout: float | None = None
    ) -> tuple[int, ...]:
        """The reply's values; DeviceTimeoutError if nobody answers, DeviceInitError if the
        answer is garbled (two servos with one ID?)."""
        answer = self.transact(servo_id, command, timeout)
        who = "any servo" if servo_id == BROADCAST_ID else f"servo {servo_id}"
        if answer.values is None:
            if answer.garbled:
                raise DeviceInitError(
                    f"garbled reply from {who} to {command.name} on {self.url}: "
                    "two servos share this ID, or the line is noisy"
                )
            raise DeviceTimeoutError(
                f"no answer from {who} to {command.name} on {self.url} within "
                f"{self.timeout if timeout is None else timeout} s "
                "(check power, wiring, baud rate, ID)"
            )
        return answer.values

    def close(self) -> None:
        if self._port.is_open:
            self._port.close()

    def __enter__(self) -> LX224Link:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
