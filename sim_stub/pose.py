"""The simulated world's ground truth on a side channel: where the trunk really is.

A real robot knows its attitude (the IMU) but not where it stands in the world. A
simulated world does, and ``gaitd sim`` records it (``/tf`` world → base_link with the
true translation) and sums it up (distance walked, whether the body fell). That knowledge
must not reach the service through the devices — the drivers would then see more than
they see on a robot — so the world sends it on a channel of its own:

- :class:`PosePublisher` (the world's plant thread): one datagram per plant step on a
  Unix datagram socket, never blocking; a datagram the reader has no room for is dropped
  (the next step sends a newer pose).
- :class:`PoseReceiver` (whoever wants the truth): drains what has arrived without
  blocking and keeps the first and the newest.

Datagram, little endian: ``d`` world monotonic time [s], ``3d`` trunk position x, y, z
[m] in the world frame (x forward at the start, z up), ``3d`` Z-Y-X attitude roll, pitch,
yaw [rad] (pitch > 0 nose down, :mod:`sim_stub.plant`), ``?`` fell: the plant's verdict,
latched (see :attr:`sim_stub.plant.Plant.fell`).
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

from sim_stub.plant import BodyState

POSE = struct.Struct("<7d?")
"""One pose datagram (module docstring)."""


@dataclass(frozen=True)
class TruePose:
    """The trunk in the world at world monotonic time ``t`` [s]: position [m], Z-Y-X
    attitude [rad], and whether the body has fallen."""

    t: float
    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    fell: bool

    def pack(self) -> bytes:
        return POSE.pack(self.t, self.x, self.y, self.z, self.roll, self.pitch, self.yaw,
                         self.fell)

    @classmethod
    def unpack(cls, data: bytes) -> TruePose:
        """Decode one datagram; :class:`ValueError` if it is not :data:`POSE` sized."""
        if len(data) != POSE.size:
            raise ValueError(f"a pose datagram has {POSE.size} bytes, got {len(data)}")
        return cls(*POSE.unpack(data))


def pose_channel() -> tuple[socket.socket, socket.socket]:
    """A connected pair of Unix datagram sockets: (world end, reader end)."""
    world, reader = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    return world, reader


class PosePublisher:
    """The world's end: sends a pose per plant step without ever blocking."""

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self._sock = sock
        self.dropped = 0  # datagrams the reader had no room for, or it was gone

    def publish(self, t: float, body: BodyState, fell: bool) -> None:
        """Send the pose of ``body`` at world monotonic time ``t`` [s]."""
        pose = TruePose(t, body.x, body.y, body.z, body.roll, body.pitch, body.yaw, fell)
        try:
            self._sock.send(pose.pack())
        except (BlockingIOError, ConnectionError):
            self.dropped += 1

    def close(self) -> None:
        self._sock.close()


class PoseReceiver:
    """The reader's end: :meth:`latest` drains the channel and keeps the newest pose;
    :attr:`first` is the oldest one it received (the world queues the poses sent before
    anyone read, up to the socket's capacity, so that is the pose at start-up)."""

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self._sock = sock
        self.first: TruePose | None = None
        self._latest: TruePose | None = None

    def latest(self) -> TruePose | None:
        """The newest pose received so far (None before the first), without blocking."""
        while True:
            try:
                data = self._sock.recv(POSE.size + 1)
            except BlockingIOError:
                return self._latest
            if not data:  # the world end was closed
                return self._latest
            self._latest = TruePose.unpack(data)
            if self.first is None:
                self.first = self._latest

    def close(self) -> None:
        self._sock.close()
