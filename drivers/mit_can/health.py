"""Per-motor and per-bus bookkeeping of an MIT CAN bus, and the health it reports.

Faults in the control tick are status values, never exceptions (STYLE §7): the trackers
count what went wrong and :class:`DriverHealth` is the snapshot the fault policy reads.

Reply accounting (the firmware sends one reply per accepted frame, docs/ref/mit-can.md §1, but the
reply names no request, so the driver judges by arrival):

- *missed*: a collect found no reply from the motor since the previous burst (sent, or
  failed to send), so its state is a tick old or older;
- *late*: a collect found more than one reply from the motor; the extra ones answered
  older bursts that had missed their own collect;
- *responding*: the motor has replied, and not missed :data:`SILENT_LIMIT` bursts in a
  row since (``consecutive_silent`` counts them);
- *waiting since*: when the oldest burst still unanswered was sent (None when the latest
  reply came after every burst); the service's one silence rule reads this
  (``firmware_host.hardware``).

Bus-level faults come from error frames (classes of Linux ``can/error.h``, docs/ref/mit-can.md §3)
and from failed ``send``/``recv`` calls (ENOBUFS when the transmit queue is full).
"""

from __future__ import annotations

import errno
from dataclasses import dataclass

import can

from drivers.mit_can.codec import ReplyDecoder, error_name
from drivers.mit_can.models import MotorJoint

SILENT_LIMIT = 3  # bursts in a row without a reply before a motor counts as not responding

# Error-frame classes (arbitration_id bits) and controller states (data[1]), can/error.h.
CAN_ERR_CRTL = 0x004
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CRTL_PASSIVE = 0x10 | 0x20  # RX passive | TX passive
CAN_ERR_CRTL_ACTIVE = 0x40


@dataclass(frozen=True)
class MotorHealth:
    """One motor's status; ``temperature`` [°C] and faults need 8-byte replies.

    ``last_reply`` is the ``now`` [s] of the collect that brought the latest reply;
    ``waiting_since`` the ``now`` [s] of the oldest burst sent after it, if any;
    ``third_last_reply`` that of the collect that brought the third-latest reply, if any (a
    motor answering three times while another's request goes unanswered proves that the
    device side, not the host, skipped it).
    """

    name: str
    can_id: int
    responding: bool
    missed: int
    late: int
    consecutive_silent: int
    malformed: int
    error_code: int
    fault: str | None
    temperature: int | None
    last_reply: float | None
    waiting_since: float | None
    third_last_reply: float | None


@dataclass(frozen=True)
class BusHealth:
    """The bus's status; counters only grow, flags follow the latest error frames."""

    error_frames: int
    bus_off: bool
    bus_off_events: int
    error_passive: bool
    ack_errors: int
    send_errors: int  # failed sends, the ENOBUFS ones included
    enobufs: int
    recv_errors: int
    foreign_frames: int  # frames that are no reply from this driver's motors
    last_error: str | None  # text of the latest transport exception


@dataclass(frozen=True)
class DriverHealth:
    """Snapshot of one driver (one bus) for the fault policy."""

    name: str
    motors: tuple[MotorHealth, ...]
    bus: BusHealth

    @property
    def ok(self) -> bool:
        """Every motor responding without a fault, and the bus not off."""
        return not self.bus.bus_off and all(m.responding and m.fault is None for m in self.motors)


class MotorTrack:
    """One motor's reply counters, and in :attr:`state` its latest state in joint units."""

    __slots__ = (
        "_decode",
        "consecutive_silent",
        "expecting",
        "joint",
        "last_reply",
        "late",
        "malformed",
        "missed",
        "replies_this_collect",
        "second_last_reply",
        "state",
        "third_last_reply",
        "waiting_since",
    )

    def __init__(self, joint: MotorJoint) -> None:
        self.joint = joint
        self.state = ReplyDecoder(joint)  # position, velocity, torque, temperature, error
        self._decode = self.state.decode
        self.last_reply: float | None = None
        self.second_last_reply: float | None = None
        self.third_last_reply: float | None = None
        self.missed = 0
        self.late = 0
        self.malformed = 0
        self.consecutive_silent = 0
        self.replies_this_collect = 0
        self.expecting = False  # a command was sent (or tried) since the last collect
        self.waiting_since: float | None = None  # oldest burst sent since the last reply

    def on_reply(self, data: bytearray | bytes, now: float) -> bool:
        """Take one reply frame; ``False`` (and counted) if its length is not configured."""
        if not self._decode(data):
            self.malformed += 1
            return False
        self.third_last_reply = self.second_last_reply
        self.second_last_reply = self.last_reply
        self.last_reply = now
        self.waiting_since = None
        self.replies_this_collect += 1
        return True

    def close_collect(self) -> None:
        """Book the collect that just ended (docs/design.md §2 step 1)."""
        n = self.replies_this_collect
        if n == 0:
            if self.expecting:  # silence after no request is no fault
                self.missed += 1
                self.consecutive_silent += 1
        else:
            self.consecutive_silent = 0
            self.late += n - 1
        self.replies_this_collect = 0
        self.expecting = False

    def snapshot(self) -> MotorHealth:
        return MotorHealth(
            name=self.joint.name,
            can_id=self.joint.can_id,
            responding=self.last_reply is not None and self.consecutive_silent < SILENT_LIMIT,
            missed=self.missed,
            late=self.late,
            consecutive_silent=self.consecutive_silent,
            malformed=self.malformed,
            error_code=self.state.error_code,
            fault=None if self.state.error_code == 0 else error_name(self.state.error_code),
            temperature=self.state.temperature,
            last_reply=self.last_reply,
            waiting_since=self.waiting_since,
            third_last_reply=self.third_last_reply,
        )


class BusTrack:
    """Error frames and transport failures of one bus."""

    def __init__(self) -> None:
        self.error_frames = 0
        self.bus_off = False
        self.bus_off_events = 0
        self.error_passive = False
        self.ack_errors = 0
        self.send_errors = 0
        self.enobufs = 0
        self.recv_errors = 0
        self.foreign_frames = 0
        self.last_error: str | None = None

    def on_error_frame(self, msg: can.Message) -> None:
        """Classify an error frame by its class bits (``arbitration_id``) and data[1]."""
        self.error_frames += 1
        classes = msg.arbitration_id
        if classes & CAN_ERR_BUSOFF:
            if not self.bus_off:
                self.bus_off_events += 1
            self.bus_off = True
        if classes & CAN_ERR_RESTARTED:
            self.bus_off = False
            self.error_passive = False
        if classes & CAN_ERR_ACK:
            self.ack_errors += 1
        if classes & CAN_ERR_CRTL and len(msg.data) > 1:
            state = msg.data[1]
            if state & CAN_ERR_CRTL_PASSIVE:
                self.error_passive = True
            elif state & CAN_ERR_CRTL_ACTIVE:
                self.error_passive = False

    def on_send_error(self, err: can.CanError) -> None:
        self.send_errors += 1
        if err.error_code == errno.ENOBUFS:
            self.enobufs += 1
        self.last_error = str(err)

    def on_recv_error(self, err: can.CanError) -> None:
        self.recv_errors += 1
        self.last_error = str(err)

    def snapshot(self) -> BusHealth:
        return BusHealth(
            error_frames=self.error_frames,
            bus_off=self.bus_off,
            bus_off_events=self.bus_off_events,
            error_passive=self.error_passive,
            ack_errors=self.ack_errors,
            send_errors=self.send_errors,
            enobufs=self.enobufs,
            recv_errors=self.recv_errors,
            foreign_frames=self.foreign_frames,
            last_error=self.last_error,
        )
