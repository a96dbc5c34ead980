"""Opening an LX bus port with pyserial, and telling whether the adapter echoes.

Ports are opened with ``serial.serial_for_url`` (STYLE §3): a device path, a pty, or any
pyserial URL (``spy://…`` for a hex dump of both directions). Reads never block
(``timeout=0``); writes give up after ``WRITE_TIMEOUT_S``. Exceptions of pyserial are
translated here, at the driver edge.
"""

from __future__ import annotations

import time
from typing import Any

import serial

from drivers.errors import DeviceIOError, DeviceNotAvailableError
from drivers.lx224.protocol import Command, decode_reply, encode_request
from drivers.lx224.wire import Frame, parse_frames

WRITE_TIMEOUT_S = 0.1


def open_port(url: str, baud: int) -> Any:
    """An open, non-blocking pyserial port; DeviceNotAvailableError when it cannot open."""
    try:
        return serial.serial_for_url(
            url, baudrate=baud, timeout=0, write_timeout=WRITE_TIMEOUT_S, exclusive=True
        )
    except (serial.SerialException, OSError, ValueError) as err:
        raise DeviceNotAvailableError(f"cannot open servo bus {url!r}: {err}") from err


def read_available(port: Any) -> bytes:
    """Whatever has arrived, without waiting; DeviceIOError when the port failed."""
    try:
        return bytes(port.read(4096))
    except (serial.SerialException, OSError) as err:
        raise DeviceIOError(f"servo bus {port.port!r} read failed: {err}") from err


def write_all(port: Any, data: bytes) -> None:
    """Hand ``data`` to the port; DeviceIOError when the port failed or stalled."""
    try:
        port.write(data)
    except (serial.SerialException, OSError) as err:
        raise DeviceIOError(f"servo bus {port.port!r} write failed: {err}") from err


def detect_echo(port: Any, servo_id: int, wait_s: float) -> bool:
    """Whether the adapter echoes the host's bytes (reference §3, echo table).

    Sends one POS_READ to ``servo_id`` and watches up to ``wait_s`` seconds: an echoing
    adapter returns the request itself (Length 3) before any reply; a non-echoing one
    returns only the reply, or nothing when the servo is absent.
    """
    request = encode_request(servo_id, Command.POS_READ)
    own = Frame(servo_id, int(Command.POS_READ))
    write_all(port, request)
    received = bytearray()
    deadline = time.monotonic() + wait_s
    frames: list[Frame] = []
    while time.monotonic() < deadline:
        received += read_available(port)
        frames = parse_frames(received).frames
        if any(decode_reply(f) is not None for f in frames):
            break  # the reply comes last, so the echo (if any) is in ``frames`` now
        time.sleep(0.0005)
    return own in frames
