"""The gaitd service loop: one tick as docs/design.md §2 draws it, on one Python thread.

``gaitd run`` and ``gaitd sim`` both build a :class:`Service` and call :meth:`Service.run`;
they differ only in the :class:`~firmware_host.hardware.Hardware` they hand it.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from types import FrameType

import numpy as np

from controllers.locomotion import Attitude, GaitCommand, Locomotion
from firmware_host.clock import DeadlineClock, LoopSnapshot, LoopStats, TickTiming
from firmware_host.commanding import CommandRefusedError, apply_command
from firmware_host.description.model import RobotDescription
from firmware_host.hardware import DeviceFault, Hardware
from firmware_host.hostload import HostLoad, describe, host_too_busy
from firmware_host.modes import DRIVEN_MODES, Event, Mode, next_mode
from firmware_host.ramp import PoseRamp
from firmware_host.recording.records import RecordLayout
from firmware_host.safety import SafetyStage
from firmware_host.sdnotify import Notifier, Watchdog
from firmware_host.service_io import ServiceLinks
from firmware_host.telemetry import Payload, status_payload
from firmware_host.tick_record import LegStates, TickRecord

# Shutdown (SIGTERM/SIGINT) walks the robot down: stop, stand, rest, unload; from an e-stop
# in which every joint still answers and is held, it crouches to the rest pose first. If
# that has not finished after this long the joints are unloaded where they are.
SHUTDOWN_TIMEOUT_S = 12.0
# Every joint must report its position this soon after entering init, or it is a fault.
INIT_TIMEOUT_S = 2.0


@dataclass
class RunSummary:
    ticks: int = 0
    overruns: int = 0
    lateness_p99_us: float = 0.0
    lateness_max_us: float = 0.0
    faults: list[str] = field(default_factory=list)
    final_mode: str = ""
    loop: LoopSnapshot | None = None  # whole-run lateness and work-time statistics


class Service:
    """Owns the tick: collect, commands, control, safety, write, publish, notify."""

    def __init__(
        self,
        description: RobotDescription,
        hardware: Hardware,
        locomotion: Locomotion,
        links: ServiceLinks,
        *,
        notifier: Notifier | None = None,
        device_pids: Sequence[int] = (),
    ) -> None:
        """``device_pids``: processes on this host that simulate the devices (``gaitd
        sim``), whose CPU wait tells a starved device from a silent one."""
        self.description = description
        self.hardware = hardware
        self.locomotion = locomotion
        self.links = links
        self.notifier = notifier or Notifier.from_environment()
        self._watchdog = Watchdog(self.notifier)
        self.period = 1.0 / description.rate_hz
        self._ticks_per_s = max(1, round(description.rate_hz))
        self.clock = DeadlineClock(self.period)
        self.stats = LoopStats(self.period)
        self.stand_pose = np.asarray(locomotion.stand_pose(), dtype=float)
        self.rest_pose = np.array([j.rest for j in description.joints])
        self.safety = SafetyStage(locomotion.layout.limits, initial=self.stand_pose)
        self.layout = RecordLayout(
            description.robot_id,
            tuple(j.name for j in description.joints),
            tuple(leg.name for leg in description.legs),
        )
        self.mode = Mode.INIT
        # The operator's command in force, and the same standing: built when a command
        # changes them, never per tick (the controller applies a command it has not seen).
        self.command_in_force = GaitCommand(description.default_gait)
        self._standing = replace(self.command_in_force, walking=False)
        self._ran: GaitCommand | None = None  # what the controller ran on this tick
        self.tick = 0
        self.t = 0.0
        self.summary = RunSummary()
        self._ramp: PoseRamp | None = None
        self._init_since = 0.0  # monotonic s: positions must be newer than this
        self._init_t = 0.0  # service time when init began
        self.now = 0.0
        self._shutdown_started: float | None = None
        self._arm_pending = False  # init has every position: arm after this tick
        self._armed = False  # the joints have torque (armed and not unloaded since)
        self._faults: list[dict[str, object]] = []  # what stopped the robot, until clear
        self._imu_fault: dict[str, object] | None = None  # while the IMU is stale
        self._signal: int | None = None  # set by the signal handler, acted on by the tick
        self._crouched_from_estop = False
        self._host_load = HostLoad(description.faults.silent_seconds_to_estop, device_pids)

    # ----------------------------------------------------------------- life cycle
    def run(
        self, duration: float | None = None, script: Callable[[Service], None] | None = None
    ) -> RunSummary:
        """Run until a signal (or ``duration`` seconds), then walk the robot down and return.

        ``script(service)`` runs at the start of every tick, before the operator's
        commands; it may call :meth:`command` (``gaitd sim`` starts walking this way).
        """
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            self.notifier.ready(f"mode {self.mode.value}")
            start = time.monotonic()
            while True:
                timing = self.clock.wait(self.hardware.serve)
                if duration is not None and timing.wake_ns / 1e9 - start >= duration:
                    self.request_shutdown()
                if script is not None:
                    script(self)
                self._tick(timing)
                work_ns = time.monotonic_ns() - timing.wake_ns
                self.stats.record(timing, work_ns)
                if self._arm_pending:
                    began = time.monotonic()
                    self._arm()
                    start += time.monotonic() - began  # ``duration`` is time in the loop
                if self._shutdown_started is not None and self._walked_down():
                    break
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            self._host_load.close()
            self.notifier.stopping()
            self.hardware.unload()
            final = self.stats.summary()
            self.summary.ticks = self.tick
            self.summary.overruns = self.clock.overruns
            self.summary.lateness_p99_us = final.lateness_p99_us
            self.summary.lateness_max_us = final.lateness_max_us
            self.summary.final_mode = self.mode.value
            self.summary.loop = final
        return self.summary

    def request_shutdown(self, why: str = "shutdown requested") -> None:
        if self._shutdown_started is None:
            self._shutdown_started = self.t
            self.notifier.status("stopping")
            self._log("info", f"{why}: stop, stand, rest, unload")

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        # Only a flag: the handler runs between any two bytecodes of the tick, where
        # printing, publishing or writing to the recorder pipe would interleave with it.
        self._signal = signum

    # ----------------------------------------------------------------- the tick
    def _tick(self, timing: TickTiming) -> None:
        now = timing.wake_ns / 1e9
        self.now = now
        dt = timing.dt_s
        self.t += dt
        self._host_load.sample(now, timing.lateness_ns / 1e9)
        self.hardware.collect(now)  # 1. collect
        self._apply_fault_policy()  # before anything is written: a lost joint gets no target
        for command in self.links.poll_commands(self.t):  # 2. commands
            command.answer(*self.command(command.verb, command.args))
        if self.links.lease_expired(now) and self.mode is Mode.WALK:
            self._log("warning", "command lease expired: stopping")
            self.command("stop", {})

        self._shutdown_step()
        target, velocity = self._control(dt)  # 3. control
        safe, velocity = self.safety.apply(target, velocity, dt)  # 4. safety
        self._write(safe, velocity, now)  # 5. write
        links = self.links
        if links.wants_records:  # 6. publish, record
            record = self._record(timing, safe, links.wants_legs(now))
            links.publish(record, now, self.stats, self.clock.overruns)
        self._watchdog.tick(now)  # 7. notify
        self.tick += 1

    def _record(self, timing: TickTiming, safe: np.ndarray, with_legs: bool) -> TickRecord:
        """What this tick did, for the links and the recorder (docs/design.md §2 step 6);
        the leg states only ``with_legs``."""
        hardware, loco, ran = self.hardware, self.locomotion, self._ran
        pose = hardware.pose()
        # Positional, in the order of the fields: keywords would triple the time.
        return TickRecord(
            self.layout,
            self.tick,
            self.t,
            timing.dt_s,
            timing.lateness_ns / 1e3,
            self.mode.value,
            ran or self._standing,
            ran is not None,
            hardware.attitude(),
            safe,
            hardware.positions,
            LegStates(
                loco.gait,
                loco.phase[0],
                loco.amplitude[0],
                loco.offset[0],
                loco.feed[0],
                loco.support[0],
                loco.duty,
            )
            if with_legs
            else None,
            None if pose is None else (pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw),
            self._active_faults(),
        )

    def _tick_command(self) -> GaitCommand:
        """The command the controller runs on in the current mode (walking only in walk)."""
        return self.command_in_force if self.mode is Mode.WALK else self._standing

    def _control(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets and velocity feed-forward for this tick, by mode."""
        self._ran = None
        zero = np.zeros_like(self.stand_pose)
        if self.mode is Mode.INIT:
            if self.hardware.fresh_since(self._init_since):
                self._arm_pending = True  # outside the tick, see _arm
            elif self.t - self._init_t > INIT_TIMEOUT_S:
                self._fault(
                    [
                        DeviceFault(name, f"no reply within {INIT_TIMEOUT_S:g} s of init")
                        for name in self.hardware.unseen_since(self._init_since)
                    ]
                )
            return self.safety.last, zero
        if self.mode in (Mode.STANDUP, Mode.REST) and self._ramp is not None:
            pose = self._ramp.step(dt)
            if self._ramp.done:
                self._transition(Event.RAMP_DONE)
            return pose, zero
        if self.mode in (Mode.STAND, Mode.WALK, Mode.STOPPING):
            self._ran = self._tick_command()
            out = self.locomotion.step(dt, self._ran, self.attitude())
            if self.mode is Mode.STOPPING and self.locomotion.is_stopped:
                self._transition(Event.STOPPED)
            return out.position[0], out.velocity[0]
        return self.safety.last, zero

    def attitude(self) -> Attitude | None:
        reading = self.hardware.attitude()
        fault = self.hardware.imu_fault() if reading is None else None
        if (fault is None) != (self._imu_fault is None):
            if fault is not None:
                self._imu_fault = _fault_entry(fault, time.time())
                self._log("warning", f"{fault}; feedback off, walking on")
            else:
                self._imu_fault = None
                self._log("info", "imu: attitude back; feedback on")
            self._status_changed()
        return reading

    def _arm(self) -> None:
        """Give the joints torque, between ticks (it blocks), once init has read every
        position; then stand up from where they are. Every bus type arms on this step."""
        self._arm_pending = False
        if self.mode is not Mode.INIT:
            return  # an estop or shutdown came first
        try:
            failed = self.hardware.arm(lambda: self._watchdog.tick(time.monotonic()))
        finally:
            self.clock.restart()  # the time spent arming is neither an overrun nor dt
        self._armed = True
        self.safety.reset(self.hardware.positions)
        if failed:
            self._fault(failed)
            return
        self._ramp = PoseRamp(self.safety.last, self.stand_pose, self.description.standup_seconds)
        self._transition(Event.READY)

    def _write(self, safe: np.ndarray, velocity: np.ndarray, now: float) -> None:
        if self.mode in DRIVEN_MODES or (
            self.mode is Mode.ESTOP
            and self._armed
            and self.description.faults.estop_action == "hold"
        ):
            self.hardware.write(safe, velocity, now)
        else:
            self.hardware.write_passive(now)

    # ----------------------------------------------------------------- commands
    def command(
        self, verb: str, args: dict[str, object]
    ) -> tuple[bool, int, dict[str, object] | str]:
        """Apply one command; returns (ok, tick it takes effect, resulting state or error).

        A refused command changes nothing."""
        try:
            if verb == "gait" or "gait" in args:
                self.locomotion.check_gait(str(args["gait"]))
            mode, command = apply_command(self.mode, self.command_in_force, verb, args)
        except (CommandRefusedError, ValueError) as err:
            self.links.record_command(self.t, verb, args, ok=False, reply=str(err))
            return False, self.tick, str(err)
        if command is not self.command_in_force:
            self.command_in_force = command
            self._standing = replace(command, walking=False)
        if mode is not self.mode:
            self._enter(mode)
        state = self.state()
        self.links.record_command(self.t, verb, args, ok=True, reply=state)
        return True, self.tick, state

    def state(self) -> Payload:
        """Mode, the command in force and the active faults: each ``{"joint", "reason",
        "since"}`` (wall-clock s), kept from an estop until ``clear``; the IMU's while stale."""
        return status_payload(self.mode.value, self.command_in_force, self._active_faults())

    def _active_faults(self) -> tuple[dict[str, object], ...]:
        if self._imu_fault is None:
            return tuple(self._faults)
        return (*self._faults, self._imu_fault)

    def _status_changed(self) -> None:
        self.links.status_changed(self.state(), self.t, self.now)

    def _transition(self, event: Event) -> None:
        self._enter(next_mode(self.mode, event))

    def _enter(self, mode: Mode) -> None:
        previous, self.mode = self.mode, mode
        if previous is Mode.ESTOP and mode is not Mode.ESTOP:
            self._faults = []  # only clear leaves estop
        if mode is Mode.INIT:
            self._init_since = self.now
            self._init_t = self.t
        elif mode is Mode.REST:
            self._ramp = PoseRamp(
                self.safety.last, self.rest_pose, self.description.standup_seconds
            )
        elif mode is Mode.STANDUP and previous is Mode.REST:
            self._ramp = PoseRamp(
                self.safety.last, self.stand_pose, self.description.standup_seconds
            )
        elif mode is Mode.UNLOADED or (
            mode is Mode.ESTOP and self.description.faults.estop_action == "unload"
        ):
            self.hardware.unload()
            self._armed = False
        self.notifier.status(f"mode {mode.value}")
        self._status_changed()
        self._log("info", f"mode {previous.value} -> {mode.value}")

    def _shutdown_step(self) -> None:
        """During shutdown, move one step down the walk → stand → rest → unloaded path."""
        if self._signal is not None:
            self.request_shutdown(f"{signal.Signals(self._signal).name} received")
        if self._shutdown_started is None:
            return
        if self.t - self._shutdown_started > SHUTDOWN_TIMEOUT_S:
            self._log("warning", "shutdown ramp timed out: unloading where the joints are")
            self._enter(Mode.UNLOADED)
            return
        # A stand-up, stop or rest under way finishes first; init never stood up: unload.
        if self.mode is Mode.WALK:
            self._transition(Event.STOP)
        elif self.mode is Mode.STAND:
            self._transition(Event.REST)
        elif self.mode is Mode.INIT:
            self._enter(Mode.UNLOADED)
        elif self.mode is Mode.ESTOP and self._may_crouch_from_estop():
            self._log("info", "every joint answers: crouching to the rest pose before unloading")
            self._crouched_from_estop = True
            self._enter(Mode.REST)

    def _may_crouch_from_estop(self) -> bool:
        """An e-stop that holds the joints, all of which still answer (an operator's
        e-stop, say), may crouch once on shutdown instead of dropping the robot."""
        return (
            not self._crouched_from_estop
            and self.description.faults.estop_action == "hold"
            and not self.hardware.lost_joints()
        )

    def _walked_down(self) -> bool:
        """Shutdown has nothing left to do: unloaded, or in an e-stop it may not leave."""
        return self.mode is Mode.UNLOADED or (
            self.mode is Mode.ESTOP and not self._may_crouch_from_estop()
        )

    # ----------------------------------------------------------------- faults
    def _apply_fault_policy(self) -> None:
        """Read the state just collected, before anything is written (docs/design.md §2): a joint
        lost in this tick gets no new target in it. Init has its own rule (every joint
        within INIT_TIMEOUT_S): nothing has torque yet, and devices may be slow to wake."""
        if self.mode in (Mode.ESTOP, Mode.UNLOADED):
            return
        lost = self.hardware.lost_joints() if self.mode is not Mode.INIT else []
        if lost:
            self._fault(self._blame(lost))
        overruns = self.stats.snapshot().overruns
        if overruns >= self.description.faults.overrun_burst and self.tick % self._ticks_per_s == 0:
            self._log("warning", f"{overruns} overruns in the last second")

    def _blame(self, lost: Sequence[DeviceFault]) -> list[DeviceFault]:
        """The joints gone quiet, and "host too busy" beside each if the host, not the
        device, is the likelier cause (:func:`~firmware_host.hostload.host_too_busy`) —
        never beside a joint whose bus kept answering the others after its request
        (:meth:`~firmware_host.hardware.Hardware.bus_kept_answering_others`)."""
        evidence = self._host_load.evidence(self.now)
        if not host_too_busy(evidence):
            return list(lost)
        why = f"host too busy ({describe(evidence)})"
        return [
            f
            if self.hardware.bus_kept_answering_others(f.joint)
            else DeviceFault(f.joint, f"{f.reason}; {why}")
            for f in lost
        ]

    def _fault(self, faults: Sequence[DeviceFault]) -> None:
        text = "; ".join(map(str, faults))
        self.summary.faults.append(text)
        since = time.time()
        self._faults = [_fault_entry(f, since) for f in faults]
        self._log("error", f"estop: {text}")
        self._enter(Mode.ESTOP)

    def _log(self, level: str, message: str) -> None:
        self.links.log(self.t, level, message)


def _fault_entry(fault: DeviceFault, since: float) -> dict[str, object]:
    """A fault as the status carries it; ``since`` in wall-clock seconds."""
    return {"joint": fault.joint, "reason": fault.reason, "since": since}


def walk_when_standing(gait: str | None = None) -> Callable[[Service], None]:
    """A :meth:`Service.run` script: the first time the robot stands, command ``walk``
    (in ``gait``, default the current one); if that is refused, log it and shut down."""
    walked = False

    def script(service: Service) -> None:
        nonlocal walked
        if not walked and service.mode is Mode.STAND:
            walked = True
            ok, _, reply = service.command("walk", {} if gait is None else {"gait": gait})
            if not ok:
                service._log("error", f"cannot walk: {reply}")
                service.request_shutdown()

    return script
