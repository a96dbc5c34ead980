"""Opening an LX bus port with pyserial, its byte stream, and whether the adapter echoes.

Ports are opened with ``serial.serial_for_url`` (STYLE §3): a device path, a pty, or any
pyserial URL (``spy://…`` for a hex dump of both directions). pyserial configures the line;
when the port is a POSIX descriptor the byte stream then uses it directly (non-blocking
``os.read``/``os.write``: two system calls fewer per transfer than pyserial's select-based
loop, and no spurious write timeout when the process is descheduled mid-call). Other URL
handlers go through pyserial. Exceptions are translated here, at the driver edge.
"""

from __future__ import annotations

import os
import select
import time
from typing import Any

import serial

from drivers.errors import DeviceIOError, DeviceNotAvailableError
from drivers.lx224.protocol import LxCommand, decode_reply, encode_request
from drivers.lx224.wire import Frame, parse_frames

WRITE_TIMEOUT_S = 0.1
_CHUNK = 4096
_GONE = select.POLLHUP | select.POLLERR | select.POLLNVAL


def open_port(url: str, baud: int) -> Any:
    """An open pyserial port (reads never block); DeviceNotAvailableError if it won't open."""
    try:
        return serial.serial_for_url(
            url, baudrate=baud, timeout=0, write_timeout=WRITE_TIMEOUT_S, exclusive=True
        )
    except (serial.SerialException, OSError, ValueError) as err:
        raise DeviceNotAvailableError(f"cannot open servo bus {url!r}: {err}") from err


class Transport:
    """Non-blocking bytes in and out of an open pyserial port; DeviceIOError on failure."""

    def __init__(self, port: Any) -> None:
        self.port = port
        self.name = str(port.port)
        self._poll = select.poll()
        try:
            self.fd: int | None = int(port.fileno())
            self._poll.register(self.fd, select.POLLIN)
        except (OSError, AttributeError, ValueError):  # URL handlers without a descriptor
            self.fd = None

    def read(self) -> bytes:
        """Whatever has arrived, without waiting."""
        try:
            if self.fd is None:
                return bytes(self.port.read(_CHUNK))
            data = os.read(self.fd, _CHUNK)
        except BlockingIOError:
            return b""
        except (serial.SerialException, OSError) as err:
            raise DeviceIOError(f"servo bus {self.name!r} read failed: {err}") from err
        if not data and any(ev & _GONE for _, ev in self._poll.poll(0)):
            raise DeviceIOError(f"servo bus {self.name!r} hung up (adapter unplugged?)")
        return data

    def write(self, data: bytes) -> None:
        """Hand all of ``data`` to the port; DeviceIOError if it fails or stays full."""
        try:
            if self.fd is None:
                self.port.write(data)
                return
            view = memoryview(data)
            while view:
                try:
                    view = view[os.write(self.fd, view) :]
                except BlockingIOError:
                    _, ready, _ = select.select([], [self.fd], [], WRITE_TIMEOUT_S)
                    if not ready:
                        raise DeviceIOError(
                            f"servo bus {self.name!r} stalled: output not accepted for "
                            f"{WRITE_TIMEOUT_S} s"
                        ) from None
        except (serial.SerialException, OSError) as err:
            raise DeviceIOError(f"servo bus {self.name!r} write failed: {err}") from err

    def discard_input(self) -> None:
        """Drop everything received so far."""
        try:
            self.port.reset_input_buffer()
        except (serial.SerialException, OSError) as err:
            raise DeviceIOError(f"servo bus {self.name!r} flush failed: {err}") from err

    def close(self) -> None:
        self.port.close()

    @property
    def is_open(self) -> bool:
        return bool(self.port.is_open)


def detect_echo(transport: Transport, servo_id: int, wait_s: float) -> bool:
    """Whether the adapter echoes the host's bytes (docs/ref/lx224hv.md §3, echo table).

    Sends one POS_READ to ``servo_id`` and watches up to ``wait_s`` seconds: an echoing
    adapter returns the request itself (Length 3) before any reply; a non-echoing one
    returns only the reply, or nothing when the servo is absent.
    """
    own = Frame(servo_id, int(LxCommand.POS_READ))
    transport.write(encode_request(servo_id, LxCommand.POS_READ))
    received = bytearray()
    deadline = time.monotonic() + wait_s
    frames: list[Frame] = []
    while time.monotonic() < deadline:
        received += transport.read()
        frames = parse_frames(received).frames
        if any(decode_reply(f) is not None for f in frames):
            break  # the reply comes last, so the echo (if any) is in ``frames`` now
        time.sleep(0.0005)
    return own in frames
