"""Enable, disable and zero, observed frame by frame on the bus (spy), sims serving live."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import can
import numpy as np
import pytest
from mitcan_rig import Leg, RigFactory, commands_to

from drivers.errors import DeviceInitError, DeviceTimeoutError
from drivers.mit_can.codec import Special, pack_command, parse_special, unpack_command
from sim_stub.mit_motor import SimMotorSpec

IDS = (1, 2, 3)


@pytest.fixture
def leg(rig: RigFactory) -> Iterator[Leg]:
    leg = rig().legs[0]
    leg.sim.start()
    yield leg
    leg.sim.close()


def _kinds(frames: list[can.Message], can_id: int) -> list[str]:
    """The host's frames to ``can_id`` as ENTER / EXIT / ZERO / CMD."""
    out = []
    for f in commands_to(frames, can_id):
        special = parse_special(bytes(f.data))
        out.append("CMD" if special is None else special.name)
    return out


def _steps(frames: list[can.Message]) -> list[tuple[list[int], list[int]]]:
    """Group the log into (host frames' IDs, reply IDs) per exchange."""
    steps: list[tuple[list[int], list[int]]] = []
    for f in frames:
        is_reply = f.arbitration_id == 0
        if not is_reply and (not steps or steps[-1][1]):
            steps.append(([], []))
        if is_reply:
            steps[-1][1].append(f.data[0])
        else:
            steps[-1][0].append(f.arbitration_id)
    return steps


def test_enable_reads_with_zero_gains_enters_then_ramps_holding_position(leg: Leg) -> None:
    leg.driver.enable(timeout=0.5, ramp=0.05)
    frames = leg.spied()
    assert leg.driver.enabled
    assert all(leg.sim.motor(i).in_motor_mode for i in IDS)
    for joint in leg.driver.joints:
        kinds = _kinds(frames, joint.can_id)
        assert kinds == ["CMD", "ENTER_MOTOR_MODE"] + ["CMD"] * 5
        cmds = [
            unpack_command(joint.motor_limits, bytes(f.data))
            for f in commands_to(frames, joint.can_id)
            if parse_special(bytes(f.data)) is None
        ]
        assert cmds[0].kp == 0.0 and cmds[0].kd == 0.0 and abs(cmds[0].torque) < 0.01
        kps = [c.kp for c in cmds[1:]]
        assert kps == sorted(kps) and kps[0] > 0 and kps[-1] == pytest.approx(joint.kp, abs=0.13)
        held = joint.to_motor(float(leg.driver.positions[leg.driver.joints.index(joint)]))
        assert all(abs(c.position - held) < 0.002 and abs(c.torque) < 0.01 for c in cmds[1:])
    # Every exchange: one frame per motor, then one reply from each before the next step.
    for sent, replies in _steps(frames):
        assert sorted(sent) == list(IDS) and sorted(replies) == list(IDS)


def test_enable_overwrites_a_stale_command_so_nothing_kicks(leg: Leg) -> None:
    stale = pack_command(leg.sim.motor(1).limits, position=0.45, velocity=0, kp=200, kd=0, torque=5)
    leg.spy.send(can.Message(arbitration_id=1, data=stale, is_extended_id=False))
    start = leg.sim.motor(1).position
    leg.driver.enable(timeout=0.5, ramp=0.05)
    assert abs(leg.sim.motor(1).position - start) < 0.005


def test_disable_zeroes_torque_then_exits(leg: Leg) -> None:
    leg.driver.enable(timeout=0.5, ramp=0.02)
    leg.spied()
    leg.driver.disable(timeout=0.5)
    frames = leg.spied()
    assert not leg.driver.enabled
    for joint in leg.driver.joints:
        assert _kinds(frames, joint.can_id) == ["CMD", "EXIT_MOTOR_MODE"]
        cmd = unpack_command(joint.motor_limits, bytes(commands_to(frames, joint.can_id)[0].data))
        assert cmd.kp == 0.0 and cmd.kd == 0.0 and abs(cmd.torque) < 0.01
        assert not leg.sim.motor(joint.can_id).in_motor_mode


def test_zero_exits_first_and_waits_for_the_motor(leg: Leg) -> None:
    leg.driver.enable(timeout=0.5, ramp=0.02)
    leg.spied()
    leg.driver.zero(timeout=2.0)
    frames = leg.spied()
    assert not leg.driver.enabled
    for joint in leg.driver.joints:
        kinds = _kinds(frames, joint.can_id)
        assert kinds[:2] == ["EXIT_MOTOR_MODE", "SET_ZERO"]
        assert set(kinds[2:]) == {"EXIT_MOTOR_MODE"} and len(kinds) >= 3
        motor = leg.sim.motor(joint.can_id)
        assert not motor.in_motor_mode and abs(motor.position) < 0.01
    zero_offsets = [j.zero_offset for j in leg.driver.joints]
    np.testing.assert_allclose(leg.driver.positions, zero_offsets, atol=0.01)
    # The zero frame went out only after every motor had confirmed leaving motor mode.
    first_zero = next(k for k, f in enumerate(frames) if f.data[7:] == bytes([Special.SET_ZERO]))
    assert sorted(f.data[0] for f in frames[:first_zero] if f.arbitration_id == 0) == list(IDS)


def test_set_zero_in_motor_mode_is_ignored_by_the_firmware(leg: Leg) -> None:
    leg.driver.enable(timeout=0.5, ramp=0.02)
    before = leg.sim.motor(2).position
    leg.spy.send(can.Message(arbitration_id=2, data=b"\xff" * 7 + b"\xfe", is_extended_id=False))
    leg.driver.disable(timeout=0.5)  # a round trip, so the zero frame was handled
    assert leg.sim.motor(2).position == pytest.approx(before, abs=0.01)
    assert abs(before) > 0.1


def test_enable_refuses_a_silent_motor_and_arms_nobody(leg: Leg) -> None:
    leg.sim.inject(2, silent=True)
    with pytest.raises(DeviceTimeoutError, match=r"no reply from leg0_thigh \(CAN ID 2\)"):
        leg.driver.enable(timeout=0.1, ramp=0.02)
    frames = leg.spied()
    assert not leg.driver.enabled
    assert all("ENTER_MOTOR_MODE" not in _kinds(frames, i) for i in IDS)
    assert not any(leg.sim.motor(i).in_motor_mode for i in IDS)


def test_enable_refuses_a_faulted_motor(leg: Leg) -> None:
    leg.sim.inject(3, error_code=2)
    with pytest.raises(DeviceInitError, match=r"leg0_knee \(CAN ID 3\) reports over-current"):
        leg.driver.enable(timeout=0.2, ramp=0.02)
    assert all("ENTER_MOTOR_MODE" not in _kinds(leg.spied(), i) for i in IDS)


def test_enable_refuses_a_joint_outside_its_limits(rig: RigFactory) -> None:
    specs = {0: [SimMotorSpec(1, position=2.0), SimMotorSpec(2), SimMotorSpec(3, position=1.0)]}
    leg = rig(specs=specs).legs[0]
    leg.sim.start()
    with pytest.raises(DeviceInitError, match=r"outside their limits.*leg0_abad at \+2\.000"):
        leg.driver.enable(timeout=0.2, ramp=0.02)
    leg.sim.close()
    assert all("ENTER_MOTOR_MODE" not in _kinds(leg.spied(), i) for i in IDS)


def test_enable_names_a_reply_length_mismatch(rig: RigFactory) -> None:
    specs = {0: [SimMotorSpec(1), SimMotorSpec(2, reply_length=6), SimMotorSpec(3, position=1)]}
    leg = rig(specs=specs).legs[0]
    leg.sim.start()
    with pytest.raises(DeviceTimeoutError, match=r"CAN ID 2\) \[1 replies not 8 bytes long\]"):
        leg.driver.enable(timeout=0.1, ramp=0.02)
    leg.sim.close()


def test_a_motor_lost_while_ramping_leaves_the_others_disarmed(leg: Leg) -> None:
    knee = leg.sim.motor(3)
    stop = threading.Event()

    def silence_after_enter() -> None:  # plays the fault: the knee drops out after 0xFC
        while not stop.is_set():
            if knee.frames_accepted >= 2:
                leg.sim.inject(3, silent=True)
                return
            stop.wait(0.0005)

    watcher = threading.Thread(target=silence_after_enter)
    watcher.start()
    try:
        with pytest.raises(DeviceTimeoutError, match=r"leg0_knee.*while ramping the gains"):
            leg.driver.enable(timeout=0.1, ramp=0.5)
    finally:
        stop.set()
        watcher.join()
    assert not leg.driver.enabled
    assert not leg.sim.motor(1).in_motor_mode and not leg.sim.motor(2).in_motor_mode
    assert _kinds(leg.spied(), 1)[-1] == "EXIT_MOTOR_MODE"


def test_disable_reports_a_silent_motor_but_exits_the_others(leg: Leg) -> None:
    leg.driver.enable(timeout=0.5, ramp=0.02)
    leg.sim.inject(1, silent=True)
    with pytest.raises(DeviceTimeoutError, match=r"leg0_abad.*while exiting motor mode"):
        leg.driver.disable(timeout=0.1)
    assert not leg.driver.enabled
    assert not leg.sim.motor(2).in_motor_mode and not leg.sim.motor(3).in_motor_mode


def test_zero_refuses_when_a_motor_does_not_answer_the_exit(leg: Leg) -> None:
    leg.sim.inject(3, silent=True)
    with pytest.raises(DeviceTimeoutError, match="while exiting motor mode before zeroing"):
        leg.driver.zero(timeout=0.2)
    assert all("SET_ZERO" not in _kinds(leg.spied(), i) for i in IDS)


def test_zero_times_out_when_a_motor_stays_away(rig: RigFactory) -> None:
    specs = {0: [SimMotorSpec(1), SimMotorSpec(2), SimMotorSpec(3, position=1.0, zero_time=5.0)]}
    leg = rig(specs=specs).legs[0]
    leg.sim.start()
    with pytest.raises(DeviceTimeoutError, match=r"leg0_knee.*coming back from zeroing"):
        leg.driver.zero(timeout=0.2)
    leg.sim.close()


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_bad_durations_are_refused_before_any_frame(leg: Leg, bad: float) -> None:
    for call in (
        lambda: leg.driver.enable(timeout=bad),
        lambda: leg.driver.enable(timeout=0.1, ramp=bad),
        lambda: leg.driver.disable(timeout=bad),
        lambda: leg.driver.zero(timeout=bad),
    ):
        with pytest.raises(ValueError, match="finite number of seconds"):
            call()
    assert leg.spied() == []
