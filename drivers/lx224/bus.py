"""The LX-224HV bus driver of the control loop: split-phase, wire-time budgeted, no threads.

One :class:`LX224Bus` per serial port (docs/design.md §2 step 1 and 5, docs/ref/lx224hv.md §5):

- ``write(targets, now)`` clamps and encodes every servo's MOVE_TIME_WRITE into one
  ``write()``, followed by the first read request if its reply fits before the next tick.
- Each further read request goes out when the previous reply has arrived (or timed out):
  ``collect(now)`` parses what arrived and transmits the next request. Calling
  :func:`serve_until` (or ``collect`` whenever :meth:`fileno` is readable or
  :attr:`wake_at` has passed) until the tick deadline gives the full read rate; a service
  that calls ``collect`` once per tick still works, with one read per tick.
- Nothing is ever transmitted while a reply is due: a write batch or torque command that
  arrives then waits until the reply is in or its deadline has passed. A reply's deadline
  is dated from the clock read *after* the port accepted the request, so a thread held up
  between planning and writing cannot declare a reply missed that is still to come.
- A read is only sent if its reply, turnaround included, is expected before the next
  tick, so only a late or missing reply can delay a write (by at most ``reply_latency``
  plus ``reply_timeout``; ``stats.batches_deferred``). The turnaround is measured per bus
  (:attr:`turnaround`): each reply's arrival after its bytes left the wire updates a
  running estimate (``timing.TurnaroundEstimate``), which starts at ``reply_latency``.
  The first read of a tick is planned with at most ``reply_latency``, so that an estimate
  inflated by a stall (or a caller that collects once per tick) cannot stop the reads
  that correct it.
- Reads go round-robin over positions, voltage and temperature at a lower rate
  (``schedule``). A servo that misses a reply is asked again at once, so one that stops
  answering is reported (``responding`` False) within a tick or two of its turn.

``now`` is the caller's CLOCK_MONOTONIC time in seconds at the moment of the call (not the
tick start): the wire-time accounting and reply deadlines are computed from it, except that
a transmission is never dated earlier than the driver's ``clock`` reads when it happens.
Device faults inside the tick are status values (:attr:`health`, :attr:`stats`,
:attr:`transport_error`), never exceptions; bad arguments raise ValueError and change nothing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Literal

import numpy as np

from drivers.errors import DeviceIOError
from drivers.lx224.health import BusStats, HealthTracker, ServoHealth
from drivers.lx224.joints import FloatArray, JointMap, ServoJoint
from drivers.lx224.port import Transport, detect_echo, open_port
from drivers.lx224.protocol import (
    UNANSWERED,
    LxCommand,
    decode_reply,
    encode_request,
    reply_length,
)
from drivers.lx224.schedule import ReadSchedule
from drivers.lx224.serve import serve_until, wait_readable
from drivers.lx224.timing import RateReport, TurnaroundEstimate, byte_time, sustainable_rate
from drivers.lx224.wire import parse_frames

DEFAULT_REPLY_LATENCY_S = 3e-4  # turnaround per read until measured (docs/ref/lx224hv.md §3)
DEFAULT_REPLY_TIMEOUT_S = 3e-3  # covers a USB adapter with its latency timer at 1 ms
_READS = (LxCommand.POS_READ, LxCommand.VIN_READ, LxCommand.TEMP_READ)
_PLAUSIBLE_UNITS = (-250, 1250)  # POS_READ is signed and may stray outside 0..1000 (§2)


@dataclass(frozen=True)
class _Pending:
    """An outstanding read: no reply to it can be complete before ``earliest`` (request
    and reply bytes on the wire from the latest clock reading before the write); its
    bytes have left the wire by ``wire_end`` at the latest (the same, dated from after the
    write), it is expected by ``expected`` and missed at ``deadline``. Anything matching
    it before ``earliest`` is a late reply to an older request."""

    index: int
    command: LxCommand
    earliest: float
    wire_end: float
    expected: float
    deadline: float


class LX224Bus:
    """The servos of one serial port, driven split-phase from the control tick.

    ``url_or_path``: device path or pyserial URL. ``servos``: the joints in the order of
    every array this object takes or returns. ``baud`` [bit/s]. ``echo``: whether the
    adapter hears its own bytes (True/False) or "auto" to find out at open.
    ``tick_period`` [s]: the service's tick, the budget for reads. ``telemetry_every``:
    one read slot in this many reads voltage or temperature (0 = never). ``move_time``
    [s]: the MOVE_TIME_WRITE time (default one tick, so servos interpolate between
    setpoints). ``reply_latency`` [s]: servo latency plus host turnaround assumed per read
    until the driver has measured it (:attr:`turnaround`).
    ``reply_timeout`` [s]: how long after the reply expected at ``reply_latency`` a read
    counts as missed (fixed: the measured turnaround plans reads, it moves no deadline).
    ``miss_limit``: consecutive misses before a servo is reported not responding.
    ``vin_range_mv``, ``max_temperature_c``: health thresholds. ``clock``: the clock
    ``now`` is read from (CLOCK_MONOTONIC), consulted only to never date a transmission
    or a reply earlier than it really happened.

    Raises DeviceNotAvailableError when the port cannot be opened, DeviceIOError when it
    fails during echo detection, ValueError for bad arguments.
    """

    def __init__(
        self,
        url_or_path: str,
        servos: Sequence[ServoJoint],
        *,
        baud: int = 115200,
        echo: bool | Literal["auto"] = "auto",
        tick_period: float = 0.01,
        telemetry_every: int = 10,
        move_time: float | None = None,
        reply_latency: float = DEFAULT_REPLY_LATENCY_S,
        reply_timeout: float = DEFAULT_REPLY_TIMEOUT_S,
        miss_limit: int = 2,
        vin_range_mv: tuple[float, float] = (9000.0, 12600.0),
        max_temperature_c: float = 75.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if tick_period <= 0 or reply_latency < 0 or reply_timeout <= 0 or baud <= 0:
            raise ValueError("tick_period, reply_timeout and baud must be > 0, latency ≥ 0")
        if telemetry_every < 0 or miss_limit < 1:
            raise ValueError("telemetry_every must be ≥ 0 and miss_limit ≥ 1")
        if echo not in (True, False, "auto"):
            raise ValueError(f"echo must be True, False or 'auto', not {echo!r}")
        self._map = JointMap(servos, tick_period if move_time is None else move_time)
        n = len(self._map.ids)
        self.url = url_or_path
        self.baud = baud
        self.tick_period = tick_period
        self.telemetry_every = telemetry_every
        self.reply_latency = reply_latency
        self._turnaround = TurnaroundEstimate(reply_latency, reply_latency + reply_timeout)
        self._tick_reads = 0
        self.reply_timeout = reply_timeout
        self._bt = byte_time(baud)
        self._clock = clock
        self._health = HealthTracker(
            self._map.ids, self._map.names, miss_limit, vin_range_mv, max_temperature_c
        )
        self._stats = BusStats()
        self._index_of = {servo_id: i for i, servo_id in enumerate(self._map.ids)}
        self._requests = {c: [encode_request(i, c) for i in self._map.ids] for c in _READS}
        self._reply_bytes = {c: reply_length(c) + 3 for c in _READS}
        self._units = np.full(n, np.nan)
        self._rx = bytearray()
        # When the wire is free of our bytes, at the earliest and at the latest.
        self._tx_free_from = -math.inf
        self._tx_free_at = -math.inf
        self._tick_end = -math.inf
        self._batch: bytes | None = None
        self._control = bytearray()
        self._pending: _Pending | None = None
        self._schedule = ReadSchedule(n, telemetry_every)
        self._swept: set[int] = set()
        self.transport_error: str | None = None
        self._port = Transport(open_port(url_or_path, baud))
        try:
            wait = 20 * self._bt + reply_latency + max(reply_timeout, 0.02)
            self.echo = detect_echo(self._port, self._map.ids[0], wait) if echo == "auto" else echo
            self._port.discard_input()
        except BaseException:
            self._port.close()
            raise

    # -- the tick -------------------------------------------------------------------------

    def collect(self, now: float) -> None:
        """Parse everything that arrived (non-blocking) and send the next read if it is due."""
        if self.transport_error is None:
            self._receive(now)
            self._pump(now)

    def write(self, targets: FloatArray, now: float) -> None:
        """Queue one tick's joint targets [rad, servo order] and transmit them when the bus
        is free: clamp, encode all MOVE_TIME_WRITEs as one write, then schedule reads.

        ValueError (nothing sent) for a wrong shape or a non-finite target."""
        radians = np.asarray(targets, dtype=np.float64)
        if radians.shape != self._map.lower.shape:
            raise ValueError(f"expected {self._map.lower.shape[0]} targets, got {radians.shape}")
        batch = self._map.encode_moves(radians)  # ValueError for non-finite targets
        if self.transport_error is not None:
            return
        self._stats.ticks += 1
        if self._batch is not None:
            self._stats.batches_superseded += 1
        self._batch = batch
        self._tick_end = now + self.tick_period
        self._tick_reads = 0
        if self._pending is not None and now < self._pending.deadline:
            self._stats.batches_deferred += 1
        self._pump(now)

    def read_only(self, now: float) -> None:
        """A tick without motion (``init``, ``unloaded``): no moves, but this tick's read
        requests are scheduled as :meth:`write` would (a move would load the servos)."""
        if self.transport_error is not None:
            return
        self._stats.ticks += 1
        self._tick_end = now + self.tick_period
        self._tick_reads = 0
        self._pump(now)

    @property
    def positions(self) -> FloatArray:
        """Last measured joint angles [rad] in servo order; NaN where never read."""
        return self._map.to_radians(self._units)

    @property
    def health(self) -> tuple[ServoHealth, ...]:
        """Per-servo health in servo order."""
        return self._health.snapshot()

    def reply_times(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per servo, in servo order and on the caller's clock [s]: its latest reply, the
        oldest read unanswered since and its third-latest reply (NaN: none): what
        :attr:`health` reports, without building it, for a fault policy that reads them
        every tick."""
        h = self._health
        return h.last_seen.copy(), h.unanswered_since.copy(), h.third_last_seen.copy()

    @property
    def stats(self) -> BusStats:
        """A copy of the bus counters."""
        return self._stats.copy()

    @property
    def wake_at(self) -> float:
        """When the driver next needs ``collect`` even if nothing arrives (inf = never)."""
        if self.transport_error is not None:
            return math.inf
        if self._pending is not None:
            return self._pending.deadline
        if self._batch is not None or self._control:
            return self._tx_free_at
        return math.inf

    def fileno(self) -> int:
        """The port's descriptor for select(); OSError for ports that have none."""
        if self._port.fd is None:
            raise OSError(f"servo bus {self.url!r} has no file descriptor")
        return self._port.fd

    @property
    def turnaround(self) -> float:
        """The turnaround per read [s] reads are planned with: measured on this bus (see
        ``timing.TurnaroundEstimate``), ``reply_latency`` until the first measurement."""
        return self._turnaround.budget

    def sustainable_rate(self, n_servos: int, tick_period: float) -> RateReport:
        """What this bus sustains for ``n_servos`` at ``tick_period`` [s], at the
        :attr:`turnaround` measured so far."""
        return sustainable_rate(n_servos, tick_period, self.baud, self._turnaround.budget)

    # -- outside the tick -----------------------------------------------------------------

    def load_all(self, now: float | None = None) -> None:
        """Torque on for every servo of the bus (LOAD_OR_UNLOAD_WRITE 1), one write."""
        self._torque(1, self._clock() if now is None else now)

    def unload_all(self, now: float | None = None) -> None:
        """Torque off for every servo of the bus (LOAD_OR_UNLOAD_WRITE 0), one write; drops
        targets not yet sent (a move would load the servos again)."""
        self._torque(0, self._clock() if now is None else now)

    def read_all_positions(self, timeout: float) -> FloatArray:
        """Read every servo's position once, blocking up to ``timeout`` [s] (start-up only).

        Returns joint radians in servo order, NaN for servos that did not answer.
        DeviceIOError if the port fails."""
        self._schedule.sweep(True)
        self._swept = set()
        self._tick_end = math.inf
        deadline = self._clock() + timeout
        try:
            while self._clock() < deadline:
                self.collect(self._clock())
                self._raise_transport_error()
                if self._schedule.sweep_done and self._pending is None:
                    break
                wait = min(self.wake_at, deadline) - self._clock()
                wait_readable([self], max(0.0, wait))
        finally:
            self._schedule.sweep(False)
            self._tick_end = -math.inf
        units = np.full(len(self._map.ids), np.nan)
        for i in self._swept:
            units[i] = self._units[i]
        return self._map.to_radians(units)

    def close(self) -> None:
        """Send any queued torque command, then close the port; safe to call twice."""
        if not self._port.is_open:
            return
        try:
            if self._control and self.transport_error is None:
                end = self._pending.deadline if self._pending else self._clock()
                time.sleep(max(0.0, end - self._clock()))
                self._port.write(bytes(self._control))
                self._control.clear()
        except DeviceIOError:
            pass
        finally:
            self._port.close()

    def __enter__(self) -> LX224Bus:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------

    def _torque(self, loaded: int, now: float) -> None:
        if not loaded and self._batch is not None:  # older targets would load them again
            self._batch = None
            self._stats.batches_superseded += 1
        for servo_id in self._map.ids:
            self._control += encode_request(servo_id, LxCommand.LOAD_OR_UNLOAD_WRITE, loaded)
        if self.transport_error is None:
            self._pump(now)

    def _raise_transport_error(self) -> None:
        if self.transport_error is not None:
            raise DeviceIOError(self.transport_error)

    def _fail(self, err: DeviceIOError) -> None:
        self.transport_error = str(err)
        self._health.transport_failed = True
        self._pending = None
        self._batch = None

    def _receive(self, now: float) -> None:
        try:
            data = self._port.read()
        except DeviceIOError as err:
            self._fail(err)
            return
        if data:
            self._rx += data
            self._parse(now)

    def _parse(self, now: float) -> None:
        result = parse_frames(self._rx)
        del self._rx[: result.consumed]
        self._stats.discarded_bytes += result.discarded
        if result.checksum_errors:
            self._stats.checksum_errors += result.checksum_errors
            if self._pending is not None:
                self._health.checksum_errors[self._pending.index] += result.checksum_errors
        for frame in result.frames:
            msg = decode_reply(frame)
            if msg is None:
                if frame.length == 3 or frame.command in UNANSWERED:
                    self._stats.echo_frames += 1
                    self._on_echo(frame.servo_id, frame.command, now)
                else:
                    self._stats.foreign_frames += 1
                continue
            index = self._index_of.get(msg.servo_id)
            if index is None:
                self._stats.foreign_frames += 1
                continue
            p = self._pending
            if (
                p is not None
                and p.index == index
                and p.command is msg.command
                and max(now, self._clock()) >= p.earliest
            ):
                self._pending = None
                self._turnaround.add(max(now, self._clock()) - p.wire_end)
                in_time = True
            else:
                self._stats.late_replies += 1
                in_time = False
            self._stats.replies += 1
            self._store(index, msg.command, msg.values[0], now, in_time)

    def _on_echo(self, servo_id: int, command: int, now: float) -> None:
        """The echo of the awaited request proves it has left by ``now``: when that is later
        than the driver assumed (an adapter slow to transmit), push the deadline back so the
        reply is not declared missed, and the bus not reused, while it may still come."""
        p = self._pending
        if p is not None and self._map.ids[p.index] == servo_id and int(p.command) == command:
            wire_end = max(now, self._clock()) + self._reply_bytes[p.command] * self._bt
            expected = wire_end + self._turnaround.budget
            if expected > p.expected:
                deadline = max(p.deadline, wire_end + self.reply_latency + self.reply_timeout)
                self._pending = _Pending(
                    p.index, p.command, p.earliest, wire_end, p.expected, deadline
                )

    def _store(self, index: int, command: LxCommand, value: int, now: float, in_time: bool) -> None:
        if command is LxCommand.POS_READ:
            if not _PLAUSIBLE_UNITS[0] <= value <= _PLAUSIBLE_UNITS[1]:
                self._stats.invalid_positions += 1
                return
            self._units[index] = value
            if self._schedule.sweeping:
                self._swept.add(index)
        elif command is LxCommand.VIN_READ:
            self._health.vin_mv[index] = value
        else:
            self._health.temperature_c[index] = value
        self._health.seen(index, now, in_time)

    def _pump(self, now: float) -> None:
        """Transmit whatever is due, never while a reply is due (the half-duplex rule)."""
        pending = self._pending
        if pending is not None:
            if now < pending.deadline:
                return
            self._pending = None
            self._stats.replies_missed += 1
            consecutive = self._health.miss(pending.index, pending.earliest)
            self._schedule.missed(pending.index, pending.command, consecutive)
            self._flush_partial(now)
        # A caller's ``now`` can be stale by a scheduling stall: plan from the clock too.
        before = max(now, self._tx_free_from, self._clock())
        out = bytearray(self._control)
        if self._batch is not None:
            if self._tx_free_at > now:  # the last batch is still on the wire
                return
            out += self._batch
        read = self._schedule.next()
        request = b""
        if read is not None:
            index, command = read
            wire = (len(out) + len(self._requests[command][index])) * self._bt
            reply_end = before + wire + self._reply_bytes[command] * self._bt
            turnaround = self._turnaround.budget
            if self._tick_reads == 0:  # so that a wrong estimate cannot stop all reads
                turnaround = min(turnaround, self.reply_latency)
            if reply_end + turnaround <= self._tick_end + 1e-9:
                request = self._requests[command][index]
                out += request
        if not out:
            return
        try:
            self._port.write(bytes(out))
        except DeviceIOError as err:
            self._fail(err)
            return
        # The bytes went out no earlier than ``before`` and no later than ``after``: the
        # reply can be complete from the first on, and is still due until the second says.
        after = max(now, self._tx_free_at, self._clock())
        self._control.clear()
        if self._batch is not None:
            self._batch = None
            self._stats.batches_sent += 1
        self._stats.bytes_sent += len(out)
        self._tx_free_from = before + len(out) * self._bt
        self._tx_free_at = after + len(out) * self._bt
        if request and read is not None:
            index, command = read
            self._schedule.sent(index, command)
            reply_bytes = self._reply_bytes[command] * self._bt
            wire_end = self._tx_free_at + reply_bytes
            # The deadline does not follow the estimate: a servo that answers late would
            # otherwise raise the estimate until it passed for answering in time.
            self._pending = _Pending(
                index,
                command,
                self._tx_free_from + reply_bytes,
                wire_end,
                wire_end + self._turnaround.budget,
                wire_end + self.reply_latency + self.reply_timeout,
            )
            self._stats.reads_sent += 1
            self._tick_reads += 1

    def _flush_partial(self, now: float) -> None:
        """After a timeout nothing more belongs to a half-received candidate frame: drop
        it byte by byte so a frame hidden behind a stray 0x55 is still found."""
        while self._rx:
            del self._rx[0]
            self._stats.discarded_bytes += 1
            self._parse(now)


__all__ = ["LX224Bus", "ServoJoint", "serve_until"]
