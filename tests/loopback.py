"""Loopback endpoints for tests: a TCP port on 127.0.0.1 that nobody listens on right now.

No test listens on the shipped 7447: a ``gaitd sim`` run beside the suite holds it.
"""

from __future__ import annotations

import socket


def free_port() -> int:
    """A loopback TCP port nobody listens on right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def free_endpoint(proto: str = "tcp") -> str:
    """A Zenoh endpoint on 127.0.0.1 at a :func:`free_port`."""
    return f"{proto}/127.0.0.1:{free_port()}"
