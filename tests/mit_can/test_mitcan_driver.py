"""The driver in the tick: routing, joint mapping, limits, unwrapping, bad input."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mitcan_rig import DT, RigFactory, commands_to, leg_joints

from drivers.mit_can import MitCanDriver, MotorJoint
from drivers.mit_can.codec import pack_reply, unpack_command
from drivers.mit_can.models import MODELS

AK80_9 = MODELS["AK80-9"]
LSB_P = 25.0 / 65535


def test_twelve_motors_on_four_buses_are_routed_by_id(rig: RigFactory) -> None:
    r = rig(n_legs=4)  # IDs 1, 2, 3 on every bus, each motor at its own position
    r.enable()
    end = r.run(0.0, 20)
    r.tick(end)
    for leg in r.legs:
        expected = [j.to_joint(leg.sim.motor(j.can_id).position) for j in leg.driver.joints]
        np.testing.assert_allclose(leg.driver.positions, expected, atol=2 * LSB_P)
        health = leg.driver.health
        assert health.ok
        assert all(m.missed == 0 and m.late == 0 for m in health.motors)
        assert health.bus.foreign_frames == 0
    # The legs really are apart: leg i's abad sits at 0.1·i rad.
    abads = [leg.driver.positions[0] for leg in r.legs]
    np.testing.assert_allclose(abads, [0.0, 0.1, 0.2, 0.3], atol=0.01)


def test_replies_in_any_order_land_on_their_motor(rig: RigFactory) -> None:
    leg = rig().legs[0]
    for can_id, p in ((3, 1.5), (1, -0.25), (2, -0.75)):  # motor frame positions
        leg.device.send(
            can.Message(
                arbitration_id=0,
                is_extended_id=False,
                data=pack_reply(AK80_9, can_id, p, 0.0, 0.0, temperature=30, error_code=0),
            )
        )
    leg.driver.collect(0.0)
    j = leg.driver.joints
    np.testing.assert_allclose(
        leg.driver.positions,
        [j[0].to_joint(-0.25), j[1].to_joint(-0.75), j[2].to_joint(1.5)],
        atol=LSB_P,
    )


def test_positions_are_nan_until_a_motor_replies(rig: RigFactory) -> None:
    leg = rig().legs[0]
    leg.driver.collect(0.0)
    assert np.isnan(leg.driver.positions).all()
    assert not leg.driver.health.ok
    assert not any(m.responding for m in leg.driver.health.motors)


def test_targets_reach_the_motor_through_sign_and_zero_offset(rig: RigFactory) -> None:
    r = rig()
    r.enable()
    leg = r.legs[0]
    target = np.array([0.3, 1.0, -1.0])
    r.run(0.0, 400, [target])  # 0.8 s of PD at kp 40
    motor = [leg.sim.motor(i).position for i in (1, 2, 3)]
    np.testing.assert_allclose(motor, [0.3, -1.0, 1.6], atol=0.02)  # thigh sign −1, knee −2.6
    np.testing.assert_allclose(leg.driver.positions, target, atol=0.02)
    velocity = np.full(3, 0.5)
    leg.driver.send(target, velocity, 1.0, kp=0.0, kd=2.0, torque=[1.0, 1.0, 1.0])
    leg.sim.step(1.0)
    cmds = [leg.sim.motor(i).command for i in (1, 2, 3)]
    assert [round(c.velocity, 1) for c in cmds] == [0.5, -0.5, 0.5]
    assert [round(c.torque, 1) for c in cmds] == [1.0, -1.0, 1.0]
    assert all(c.kp == 0.0 and c.kd == pytest.approx(2.0, abs=0.002) for c in cmds)


def test_targets_outside_the_limits_are_clamped_on_the_wire(rig: RigFactory) -> None:
    r = rig()
    r.enable()
    leg = r.legs[0]
    leg.spied()
    for target in ([9.0, 9.0, 9.0], [-9.0, -9.0, -9.0], [1e300, -1e300, 1e300]):
        leg.driver.send(np.array(target), np.zeros(3), 0.0)
    sent = leg.spied()
    for joint in leg.driver.joints:
        for frame in commands_to(sent, joint.can_id):
            q = joint.to_joint(unpack_command(joint.motor_limits, bytes(frame.data)).position)
            assert joint.lower <= q <= joint.upper


@given(
    sign=st.sampled_from([1, -1]),
    zero=st.floats(-3, 3),
    lower=st.floats(-6, 6),  # with zero and width: motor positions within ±12 rad
    width=st.floats(0.01, 3),
    q=st.floats(allow_nan=False, allow_infinity=False),
)
def test_no_target_ever_encodes_outside_the_joint_limits(
    sign: int, zero: float, lower: float, width: float, q: float
) -> None:
    joint = MotorJoint(1, "j", lower, lower + width, kp=1, kd=0.1, sign=sign, zero_offset=zero)
    with can.Bus(interface="virtual", channel="mitcan-hypothesis-limits") as bus:
        driver = MitCanDriver(bus, [joint])
        frame = driver.command_frame(0, position=q, velocity=0.0, kp=1.0, kd=0.1, torque=0.0)
    sent = joint.to_joint(unpack_command(joint.motor_limits, frame).position)
    assert joint.lower <= sent <= joint.upper
    if joint.lower <= q <= joint.upper:
        assert abs(sent - q) <= LSB_P * 1.001


def test_positions_unwrap_across_the_protocol_range(rig: RigFactory) -> None:
    def wide(prefix: str) -> list[MotorJoint]:
        return [MotorJoint(i, f"{prefix}_{i}", -12.0, 12.0, kp=0.0, kd=0.0) for i in (1, 2, 3)]

    r = rig(joints=wide)
    r.enable()
    leg = r.legs[0]
    now = 0.0
    # Steps below half the 25 rad range between replies, as unwrapping needs.
    for p in (12.0, 12.4, 12.8, 13.5, 20.0, 26.0, 30.0, 24.0, 12.6, 12.2, 0.0, -6, -13.0, -20.0):
        with leg.sim.lock:
            for i in (1, 2, 3):
                leg.sim.motor(i).position, leg.sim.motor(i).velocity = p, 0.0
        r.tick(now)
        r.tick(now + DT)
        now += 2 * DT
        assert leg.driver.positions == pytest.approx([p] * 3, abs=2 * LSB_P)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"position": [0.0, math.nan, 0.0]}, "position must be finite"),
        ({"position": [0.0, 0.0]}, r"position must have shape \(3,\)"),
        ({"position": 0.0}, r"position must have shape \(3,\)"),
        ({"velocity": [0.0, math.inf, 0.0]}, "velocity must be finite"),
        ({"kp": -1.0}, "kp must be >= 0"),
        ({"kd": [1.0, 1.0, math.nan]}, "kd must be finite"),
        ({"torque": [[1.0]]}, r"torque must have shape \(3,\)"),
    ],
)
def test_bad_commands_raise_and_send_nothing(
    rig: RigFactory, kwargs: dict[str, object], message: str
) -> None:
    r = rig()
    r.enable()
    leg = r.legs[0]
    leg.spied()
    last = leg.driver.last_send
    args: dict[str, object] = {"position": leg.hold(), "velocity": np.zeros(3)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        leg.driver.send(args.pop("position"), args.pop("velocity"), 5.0, **args)  # type: ignore[arg-type]
    assert leg.spied() == []
    assert leg.driver.last_send == last


def test_send_before_enable_is_refused(rig: RigFactory) -> None:
    leg = rig().legs[0]
    with pytest.raises(RuntimeError, match="before enable"):
        leg.driver.send(np.zeros(3), np.zeros(3), 0.0)
    assert leg.spied() == []


def test_foreign_and_malformed_frames_are_counted_not_routed(rig: RigFactory) -> None:
    leg = rig().legs[0]
    good = pack_reply(AK80_9, 1, 0.5, 0.0, 0.0, temperature=30, error_code=0)
    for msg in (
        can.Message(arbitration_id=0, data=good, is_extended_id=True),  # extended ID
        can.Message(arbitration_id=5, data=good, is_extended_id=False),  # not CAN_MASTER
        can.Message(arbitration_id=0, data=b"\x09" + good[1:], is_extended_id=False),  # ID 9
        can.Message(arbitration_id=0, data=b"", is_extended_id=False),
    ):
        leg.device.send(msg)
    leg.device.send(
        can.Message(arbitration_id=0, data=pack_reply(AK80_9, 2, 0.5, 0, 0), is_extended_id=False)
    )  # 6 bytes, but the thigh is configured for 8
    leg.driver.collect(0.0)
    health = leg.driver.health
    assert health.bus.foreign_frames == 4
    assert health.motors[1].malformed == 1
    assert np.isnan(leg.driver.positions).all()


@pytest.mark.parametrize(
    ("motors", "master_id", "message"),
    [
        ([], 0, "at least one motor"),
        (leg_joints()[:1] * 2, 0, "duplicate CAN IDs"),
        (leg_joints(), 2, "master_id 2"),
    ],
)
def test_bad_driver_configuration_is_refused(
    motors: list[MotorJoint], master_id: int, message: str
) -> None:
    with (
        can.Bus(interface="virtual", channel="mitcan-bad-config") as bus,
        pytest.raises(ValueError, match=message),
    ):
        MitCanDriver(bus, motors, name="legX", master_id=master_id)


def test_collects_without_a_burst_are_not_silence(rig: RigFactory) -> None:
    r = rig()
    r.enable()
    leg = r.legs[0]
    for k in range(10):
        leg.driver.collect(k * DT)
    health = leg.driver.health
    assert health.ok
    assert all(m.missed == 0 and m.consecutive_silent == 0 for m in health.motors)
