"""The simulated motors behave like the firmware (the contract the driver is tested against)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import can
import pytest

from drivers.mit_can.codec import (
    Special,
    pack_command,
    special_frame,
    unpack_reply,
)
from drivers.mit_can.models import MODELS
from sim_stub.mit_motor import SimMitMotors, SimMotorSpec

AK = MODELS["AK80-9"]
_serial = itertools.count()


class Bench:
    """A host bus and one sim on a fresh channel, driven by hand with raw frames."""

    def __init__(self, specs: list[SimMotorSpec]) -> None:
        channel = f"mitcan-sim-{next(_serial)}"
        self.host = can.Bus(interface="virtual", channel=channel)
        self.device = can.Bus(interface="virtual", channel=channel)
        self.sim = SimMitMotors(self.device, specs)
        self.now = 0.0

    def send(self, can_id: int, data: bytes, *, extended: bool = False) -> None:
        self.host.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=extended))

    def step(self, dt: float = 0.002) -> list[can.Message]:
        self.now += dt
        self.sim.step(self.now)
        replies = []
        while (msg := self.host.recv(timeout=0)) is not None:
            replies.append(msg)
        return replies

    def command(self, can_id: int, p: float, kp: float, kd: float = 1.0, t: float = 0.0) -> None:
        self.send(can_id, pack_command(AK, position=p, velocity=0.0, kp=kp, kd=kd, torque=t))

    def close(self) -> None:
        self.sim.close()
        self.host.shutdown()
        self.device.shutdown()


@pytest.fixture
def bench() -> Iterator[Bench]:
    b = Bench([SimMotorSpec(1), SimMotorSpec(2, reply_length=6, position=0.5)])
    yield b
    b.close()


def test_one_reply_per_frame_packed_before_the_frame_is_applied(bench: Bench) -> None:
    bench.send(1, special_frame(Special.ENTER_MOTOR_MODE))
    bench.send(1, special_frame(Special.EXIT_MOTOR_MODE))
    bench.send(2, special_frame(Special.SET_ZERO))
    replies = bench.step()
    assert [(r.arbitration_id, r.data[0], r.dlc, r.is_extended_id) for r in replies] == [
        (0, 1, 8, False),
        (0, 1, 8, False),
        (0, 2, 6, False),
    ]
    # The zero's own reply still shows the old position; afterwards the motor reads 0.
    assert unpack_reply(AK, bytes(replies[2].data)).position == pytest.approx(0.5, abs=1e-3)
    assert bench.sim.motor(2).position == 0.0


def test_commands_move_the_motor_only_in_motor_mode(bench: Bench) -> None:
    bench.command(1, p=1.0, kp=50.0)
    for _ in range(100):
        bench.step()
    assert bench.sim.motor(1).position == 0.0 and not bench.sim.motor(1).in_motor_mode
    bench.send(1, special_frame(Special.ENTER_MOTOR_MODE))  # the stored command is replayed
    for _ in range(300):
        bench.step()
    assert bench.sim.motor(1).position == pytest.approx(1.0, abs=0.01)  # the "initial kick"


def test_pd_dynamics_settle_and_torque_saturates(bench: Bench) -> None:
    bench.send(1, special_frame(Special.ENTER_MOTOR_MODE))
    bench.command(1, p=-0.8, kp=30.0, kd=1.5)
    bench.step()
    assert bench.sim.motor(1).torque() == pytest.approx(-18.0)  # 30 × 0.8 > T_MAX
    for _ in range(500):
        bench.command(1, p=-0.8, kp=30.0, kd=1.5)
        bench.step()
    motor = bench.sim.motor(1)
    assert motor.position == pytest.approx(-0.8, abs=0.005) and abs(motor.velocity) < 0.05


def test_zero_only_in_menu_and_deaf_while_zeroing(bench: Bench) -> None:
    motor = bench.sim.motor(2)
    bench.send(2, special_frame(Special.ENTER_MOTOR_MODE))
    bench.send(2, special_frame(Special.SET_ZERO))
    assert len(bench.step()) == 2 and motor.position == 0.5  # ignored in motor mode
    bench.send(2, special_frame(Special.EXIT_MOTOR_MODE))
    bench.send(2, special_frame(Special.SET_ZERO))
    bench.send(2, special_frame(Special.EXIT_MOTOR_MODE))
    assert len(bench.step()) == 2 and motor.position == 0.0  # the third frame went unheard
    bench.step(0.06)  # zero_time 0.05 s
    bench.send(2, special_frame(Special.EXIT_MOTOR_MODE))
    assert len(bench.step()) == 1


def test_watchdog_drops_the_command_after_can_timeout() -> None:
    b = Bench([SimMotorSpec(1, can_timeout=0.01)])
    try:
        b.send(1, special_frame(Special.ENTER_MOTOR_MODE))
        b.command(1, p=1.0, kp=50.0, t=2.0)
        b.step()
        assert b.sim.motor(1).torque() > 0
        b.step(0.005)
        assert not b.sim.motor(1).watchdog_tripped
        b.step(0.02)
        motor = b.sim.motor(1)
        assert motor.watchdog_tripped and motor.torque() == 0.0 and motor.command.kp == 0.0
    finally:
        b.close()


def test_frames_the_firmware_would_not_accept_get_no_reply(bench: Bench) -> None:
    bench.send(1, special_frame(Special.ENTER_MOTOR_MODE), extended=True)
    bench.send(1, b"\x00" * 6)
    bench.send(7, special_frame(Special.ENTER_MOTOR_MODE))
    assert bench.step() == []
    assert bench.sim.motor(1).frames_accepted == 0


def test_replies_wrap_beyond_p_max_like_the_firmware(bench: Bench) -> None:
    bench.sim.motor(1).position = 13.0
    bench.send(1, special_frame(Special.EXIT_MOTOR_MODE))
    reply = unpack_reply(AK, bytes(bench.step()[0].data))
    assert reply.position == pytest.approx(13.0 - 25.0, abs=1e-3)


def test_delay_holds_replies_until_due(bench: Bench) -> None:
    bench.sim.inject(1, delay=0.005)
    bench.send(1, special_frame(Special.EXIT_MOTOR_MODE))
    assert bench.step(0.001) == []
    assert bench.step(0.002) == []
    assert len(bench.step(0.003)) == 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"can_id": 2, "error_code": 1}, "need 8-byte replies"),
        ({"can_id": 1, "error_code": 300}, "0–255"),
        ({"can_id": 1, "delay": -1.0}, "delay must be >= 0"),
        ({"can_id": 1, "temperature": 400}, "temperature"),
        ({"can_id": 9, "silent": True}, "no sim motor with CAN ID 9"),
    ],
)
def test_bad_injections_are_refused_and_change_nothing(
    bench: Bench, kwargs: dict[str, object], message: str
) -> None:
    can_id = kwargs.pop("can_id")
    with pytest.raises(ValueError, match=message):
        bench.sim.inject(can_id, **kwargs)  # type: ignore[arg-type]
    motor = bench.sim.motor(1)
    assert (motor.error_code, motor.delay, motor.temperature, motor.silent) == (0, 0.0, 30, False)


def test_bad_specs_and_bus_errors_are_refused(bench: Bench) -> None:
    with pytest.raises(ValueError, match="unknown bus error"):
        bench.sim.inject_bus_error("smoke")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="inertia must be > 0"):
        SimMotorSpec(1, inertia=0.0)
    with pytest.raises(ValueError, match="duplicate sim motor CAN IDs"):
        SimMitMotors(bench.device, [SimMotorSpec(1), SimMotorSpec(1)])
    assert bench.step() == []


def test_serving_thread_answers_and_stops(bench: Bench) -> None:
    with bench.sim:
        bench.sim.start()
        with pytest.raises(RuntimeError, match="already serving"):
            bench.sim.start()
        with pytest.raises(RuntimeError, match="serving thread runs"):
            bench.sim.step(1.0)
        bench.send(1, special_frame(Special.EXIT_MOTOR_MODE))
        assert bench.host.recv(timeout=2.0) is not None
