"""The MIT-protocol actuator driver for one CAN bus (issue 4; docs/design.md §2 split-phase I/O).

One :class:`MitCanDriver` owns the motors of one python-can bus (socketcan on the robot,
``virtual`` or ``socketcand`` in tests). In the control tick it does two things and never
blocks: :meth:`~MitCanDriver.collect` drains the receive queue and routes replies by their
motor-ID byte, :meth:`~MitCanDriver.send` writes one burst of command frames (standard
11-bit IDs). No python-can Notifier thread is involved. Device faults are counted in
:attr:`~MitCanDriver.health`, never raised in the tick.

Disarmed, :meth:`~MitCanDriver.poll` takes the place of ``send``: it reads the motors'
state and commands nothing. Outside the tick, :meth:`~MitCanDriver.enable`,
:meth:`~MitCanDriver.disable` and :meth:`~MitCanDriver.zero` run the blocking safe
sequences of :mod:`.sequences`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import can
import numpy as np
import numpy.typing as npt

from drivers.mit_can import sequences
from drivers.mit_can.codec import CommandEncoder
from drivers.mit_can.health import BusTrack, DriverHealth, MotorTrack
from drivers.mit_can.models import MotorJoint

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

# Frames drained per collect at most, so that a flooded bus cannot stall the tick
# (a 1 Mbit/s bus carries at most ~8 000 frames/s, 16 per 2 ms tick).
MAX_FRAMES_PER_COLLECT = 64
_finite = math.isfinite


class MitCanDriver:
    """MIT-protocol motors on one CAN bus, in joint units (:class:`MotorJoint`).

    ``bus`` is any open python-can bus; the caller owns it (opens and shuts it down).
    ``master_id`` is the firmware's CAN_MASTER, the ID the replies are sent with.
    """

    def __init__(
        self,
        bus: can.BusABC,
        motors: Sequence[MotorJoint],
        name: str = "leg0",
        master_id: int = 0,
    ) -> None:
        joints = tuple(motors)
        if not joints:
            raise ValueError(f"{name}: a driver needs at least one motor")
        ids = [j.can_id for j in joints]
        if len(set(ids)) != len(ids):
            raise ValueError(f"{name}: duplicate CAN IDs {sorted(ids)}")
        if master_id in ids or not 0 <= master_id <= 0x7FF:
            raise ValueError(f"{name}: master_id {master_id} must be 0–0x7FF and no motor's ID")
        self.name = name
        self.joints = joints
        self._bus = bus
        self._master_id = master_id
        self._tracks = [MotorTrack(j) for j in joints]
        self._by_id = {j.can_id: t for j, t in zip(joints, self._tracks, strict=True)}
        self._encoders = [CommandEncoder(j) for j in joints]
        self._framers = [e.frame for e in self._encoders]
        self._bus_track = BusTrack()
        self._walk_kp = [j.kp for j in joints]
        self._walk_kd = [j.kd for j in joints]
        self._zeros = [0.0] * len(joints)
        self._enabled = False
        self.last_send: float | None = None  # ``now`` of the latest burst [s]

    # --- state -----------------------------------------------------------------------

    @property
    def enabled(self) -> bool:
        """True between a successful :meth:`enable` and :meth:`disable` / :meth:`zero`."""
        return self._enabled

    @property
    def positions(self) -> FloatArray:
        """Joint angles [rad], unwrapped; NaN for a motor that has never replied."""
        return np.array([t.state.position for t in self._tracks])

    @property
    def velocities(self) -> FloatArray:
        """Joint velocities [rad/s]; NaN before the first reply."""
        return np.array([t.state.velocity for t in self._tracks])

    @property
    def torques(self) -> FloatArray:
        """Joint torques [N·m] as the motors report them; NaN before the first reply."""
        return np.array([t.state.torque for t in self._tracks])

    @property
    def health(self) -> DriverHealth:
        """Per-motor and bus status now (:mod:`.health`); a fresh snapshot per call."""
        return DriverHealth(
            name=self.name,
            motors=tuple(t.snapshot() for t in self._tracks),
            bus=self._bus_track.snapshot(),
        )

    def reply_times(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per motor, the ``now`` [s] of the collect that brought its latest reply (-inf:
        none yet), of its oldest burst unanswered since (NaN: none) and of its third-latest
        reply (NaN: fewer than three): what :attr:`health` reports, without building it,
        for a fault policy that reads them every tick."""
        tracks = self._tracks
        return (
            np.array([-np.inf if t.last_reply is None else t.last_reply for t in tracks]),
            np.array([np.nan if t.waiting_since is None else t.waiting_since for t in tracks]),
            np.array(
                [np.nan if t.third_last_reply is None else t.third_last_reply for t in tracks]
            ),
        )

    @property
    def bus_off(self) -> bool:
        """True while the latest error frames put the bus off (:attr:`health`'s ``bus_off``)."""
        return self._bus_track.bus_off

    # --- the tick --------------------------------------------------------------------

    def collect(self, now: float) -> None:
        """Drain the receive queue without blocking and book the replies (docs/design.md §2 step 1).

        ``now`` [s, monotonic] stamps the replies. Transport errors are counted in
        :attr:`health`; they never propagate.
        """
        self._drain(now)
        for track in self._tracks:
            track.close_collect()

    def send(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        now: float,
        *,
        kp: ArrayLike | None = None,
        kd: ArrayLike | None = None,
        torque: ArrayLike | None = None,
    ) -> None:
        """Write one burst of commands, one frame per motor (docs/design.md §2 step 5).

        ``position`` [rad] and ``velocity`` [rad/s] are joint-unit vectors, one entry per
        motor in constructor order; positions are clamped to the joint limits. ``kp``
        [N·m/rad], ``kd`` [N·m·s/rad] and ``torque`` [N·m] are scalars or vectors and
        default to the walking gains and zero torque. ``now`` [s] is the tick time.

        A non-finite value, a negative gain or a wrong shape raises ``ValueError`` before
        any frame is sent; so does calling this before :meth:`enable`. Failed sends are
        counted in :attr:`health`.
        """
        if not self._enabled:
            raise RuntimeError(f"{self.name}: send() before enable(); the motors are not armed")
        n = len(self._tracks)
        q = _vector("position", position, n, scalar_ok=False)
        v = _vector("velocity", velocity, n, scalar_ok=False)
        kps = self._walk_kp if kp is None else _vector("kp", kp, n, scalar_ok=True, gain=True)
        kds = self._walk_kd if kd is None else _vector("kd", kd, n, scalar_ok=True, gain=True)
        ts = self._zeros if torque is None else _vector("torque", torque, n, scalar_ok=True)
        frames = [
            frame(a, b, c, d, e)
            for frame, a, b, c, d, e in zip(self._framers, q, v, kps, kds, ts, strict=True)
        ]
        self._write(frames, now)
        self.last_send = now

    def poll(self, now: float) -> None:
        """Ask every motor for its state and command no torque (the tick while disarmed).

        One zero-gain, zero-torque frame per motor at its measured position: harmless in
        MENU state, where it also overwrites the stored command the firmware would replay
        on entering motor mode, and limp in motor mode. Failed sends are counted in
        :attr:`health`.
        """
        self._write(sequences.idle_frames(self), now)
        self.last_send = now

    # --- safe sequences (blocking, outside the tick) ---------------------------------

    def enable(self, timeout: float = 0.1, ramp: float = 0.5) -> None:
        """Arm the motors: read state with zero gains, enter motor mode, ramp the gains.

        ``timeout`` [s] bounds each wait for replies; ``ramp`` [s] is how long the gains
        take to rise from zero to the walking gains while holding the measured position.
        Raises :class:`~drivers.errors.DeviceTimeoutError` or
        :class:`~drivers.errors.DeviceInitError`; the motors are then left disarmed.
        """
        self._enabled = False
        sequences.enable(self, timeout, ramp)
        self._enabled = True

    def disable(self, timeout: float = 0.1) -> None:
        """Zero torque, then exit motor mode; see :func:`.sequences.disable`."""
        self._enabled = False
        sequences.disable(self, timeout)

    def zero(self, timeout: float = 3.0) -> None:
        """Set the current positions as the motors' zero; see :func:`.sequences.zero`."""
        self._enabled = False
        sequences.zero(self, timeout)

    # --- used by the sequences -------------------------------------------------------

    def command_frame(
        self, index: int, *, position: float, velocity: float, kp: float, kd: float, torque: float
    ) -> bytes:
        """The command frame for motor ``index``, joint units, position clamped to limits."""
        return self._encoders[index].frame(position, velocity, kp, kd, torque)

    def forget_positions(self) -> None:
        """Restart position unwrapping (the motors' zero moved)."""
        for track in self._tracks:
            track.state.forget_position()

    def transact(self, frames: Sequence[bytes], timeout: float) -> list[bool]:
        """Send ``frames[i]`` to motor ``i`` and wait up to ``timeout`` [s] for every reply.

        Blocking; for the safe sequences only. Returns, per motor, whether a valid reply
        arrived. Replies update the state exactly as in :meth:`collect`.
        """
        self._drain(time.monotonic())
        for track in self._tracks:
            track.replies_this_collect = 0
        self._write(frames, time.monotonic())
        deadline = time.monotonic() + timeout
        while True:
            answered = [t.replies_this_collect > 0 for t in self._tracks]
            remaining = deadline - time.monotonic()
            if all(answered) or remaining <= 0:
                break
            try:
                msg = self._bus.recv(timeout=remaining)
            except (can.CanError, OSError) as err:
                self._bus_track.on_recv_error(_can_error(err))
                break
            if msg is not None:
                self._route(msg, time.monotonic())
        for track in self._tracks:
            track.replies_this_collect = 0
            track.expecting = False
        return answered

    # --- internals -------------------------------------------------------------------

    def _write(self, frames: Sequence[bytes], now: float) -> None:
        bus, on_error = self._bus, self._bus_track.on_send_error
        for track, data in zip(self._tracks, frames, strict=True):
            msg = can.Message(
                arbitration_id=track.joint.can_id, data=data, is_extended_id=False, check=False
            )
            track.expecting = True  # a failed send leaves the state as stale as a lost reply
            if track.waiting_since is None:
                track.waiting_since = now
            try:
                bus.send(msg, timeout=0)
            except (can.CanError, OSError) as err:
                on_error(_can_error(err))

    def _drain(self, now: float) -> None:
        recv = self._bus.recv
        for _ in range(MAX_FRAMES_PER_COLLECT):
            try:
                msg = recv(timeout=0)
            except (can.CanError, OSError) as err:
                self._bus_track.on_recv_error(_can_error(err))
                return
            if msg is None:
                return
            self._route(msg, now)

    def _route(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            self._bus_track.on_error_frame(msg)
            return
        data = msg.data
        track = self._by_id.get(data[0]) if data else None
        if (
            track is None
            or msg.arbitration_id != self._master_id
            or msg.is_extended_id
            or msg.is_remote_frame
        ):
            self._bus_track.foreign_frames += 1
            return
        track.on_reply(data, now)


def _can_error(err: can.CanError | OSError) -> can.CanError:
    """A transport's own OSError (socketcand's TCP link gone: broken pipe, reset) as the
    CanError the health counters take, so it is counted like any failed send or read."""
    if isinstance(err, can.CanError):
        return err
    return can.CanOperationError(str(err), error_code=err.errno)


def _vector(
    name: str, value: ArrayLike, n: int, *, scalar_ok: bool, gain: bool = False
) -> list[float]:
    """``value`` as ``n`` finite floats (a scalar broadcasts if ``scalar_ok``)."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
        values: list[float] = value.tolist()  # the loop's usual case, without a copy
    else:
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0 and scalar_ok:
            values = [float(arr)] * n
        elif arr.shape == (n,):
            values = arr.tolist()
        else:
            raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    for x in values:
        if not _finite(x):
            raise ValueError(f"{name} must be finite, got {values}")
        if gain and x < 0.0:
            raise ValueError(f"{name} must be >= 0, got {values}")
    return values
