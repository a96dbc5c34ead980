"""The simulated bus honours the device side of the contract, seen through a raw pty."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import serial

from drivers.lx224.protocol import MAX_SPEED_UNITS_S, LxCommand, decode_reply, encode_request
from drivers.lx224.wire import BROADCAST_ID, parse_frames
from sim_stub.lx224_bus import SimServoBus, wired_and
from sim_stub.lx224_faults import (
    Absent,
    BadChecksum,
    DelayReplies,
    DropReplies,
    Echo,
    Silent,
    StrayBytes,
)
from sim_stub.lx224_servo import FLASH_BUSY_S

MakeSim = Callable[..., SimServoBus]
RawPort = Callable[[str], serial.Serial]


def _ask(port: serial.Serial, servo_id: int, command: LxCommand, n: int = 8) -> bytes:
    port.reset_input_buffer()
    port.write(encode_request(servo_id, command))
    return bytes(port.read(n))


def _values(raw: bytes) -> list[tuple[int, ...]]:
    out = []
    for frame in parse_frames(raw).frames:
        msg = decode_reply(frame)
        if msg is not None:
            out.append(msg.values)
    return out


def test_reply_is_byte_exact_and_arrives_after_its_wire_time(
    make_sim: MakeSim, raw_port: RawPort
) -> None:
    sim = make_sim([1, 2], positions=[500, 612])
    port = raw_port(sim.port)
    start = time.monotonic()
    reply = _ask(port, 2, LxCommand.POS_READ)
    elapsed = time.monotonic() - start
    assert reply == bytes.fromhex("55 55 02 05 1C 64 02 76")
    assert elapsed >= 14 * 10 / 115200  # 6 request bytes + 8 reply bytes at 86.8 µs
    assert sim.collisions == 0 and sim.frames_heard == 1


def test_move_interpolates_at_the_commanded_time_and_respects_the_speed_limit(
    make_sim: MakeSim, raw_port: RawPort
) -> None:
    sim = make_sim([1], positions=[0])
    port = raw_port(sim.port)
    servo = sim.servo(1)
    assert not servo.loaded
    port.write(encode_request(1, LxCommand.MOVE_TIME_WRITE, 1000, 0))  # 1000 units "at once"
    deadline = time.monotonic() + 5
    while not servo.loaded and time.monotonic() < deadline:
        time.sleep(0.001)
    assert servo.loaded, "a move loads the servo"
    # The sim dates positions by its clock when asked, so the speed between two readings
    # is judged by the time that passed between them, however late this process runs.
    before_first = time.monotonic()
    first = servo.position_units
    after_first = time.monotonic()
    time.sleep(0.1)
    before_second = time.monotonic()
    second = servo.position_units
    after_second = time.monotonic()
    assert first < 1000, "the move jumped instead of running at the speed limit (0.72 s)"
    assert second - first <= MAX_SPEED_UNITS_S * (after_second - before_first) + 1e-6
    assert second - first >= min(MAX_SPEED_UNITS_S * (before_second - after_first),
                                 1000 - first) - 1e-6
    while servo.position_units < 1000 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert servo.position_units == pytest.approx(1000)
    assert _values(_ask(port, 1, LxCommand.POS_READ)) == [(1000,)]
    assert servo.angle_rad == pytest.approx((1000 - 500) * 0.24 * 3.141592653589793 / 180)


def test_angle_limits_clamp_moves_and_unload_holds_position(
    make_sim: MakeSim, raw_port: RawPort
) -> None:
    sim = make_sim([4])
    port = raw_port(sim.port)
    port.write(encode_request(4, LxCommand.ANGLE_LIMIT_WRITE, 400, 600))
    time.sleep(FLASH_BUSY_S + 0.02)
    port.write(encode_request(4, LxCommand.MOVE_TIME_WRITE, 900, 0))
    time.sleep(0.2)
    assert sim.servo(4).position_units == pytest.approx(600)
    port.write(encode_request(4, LxCommand.MOVE_TIME_WRITE, 400, 1000))
    time.sleep(0.1)
    port.write(encode_request(4, LxCommand.LOAD_OR_UNLOAD_WRITE, 0))
    time.sleep(0.05)
    held = sim.servo(4).position_units
    time.sleep(0.1)
    assert sim.servo(4).position_units == pytest.approx(held)
    assert 400 < held < 600


def test_host_sending_during_a_reply_is_a_collision(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([1, 2])
    port = raw_port(sim.port)
    port.write(encode_request(1, LxCommand.POS_READ) + encode_request(2, LxCommand.POS_READ))
    raw = bytes(port.read(16))
    assert sim.collisions == 1
    assert (500,) in _values(raw), "the second reply was clean"
    assert len(_values(raw)) == 1, "the first reply was garbled by the host's bytes"


def test_duplicate_ids_clash_into_garbage(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([3, 3])
    port = raw_port(sim.port)
    raw = _ask(port, 3, LxCommand.POS_READ)
    assert sim.reply_clashes == 1
    assert raw and _values(raw) == []
    assert parse_frames(raw).frames == []


def test_wired_and_of_aligned_identical_streams_is_the_stream() -> None:
    assert wired_and([(0.0, b"\x55\x01"), (0.0, b"\x55\x01")], 1.0) == (0.0, b"\x55\x01")
    _, garbled = wired_and([(0.0, b"\x55\x01"), (1.0, b"\x55\x01")], 1.0)
    assert garbled != b"\x55\x01"


def test_broadcast_reads_are_unanswered_except_id_read(
    make_sim: MakeSim, raw_port: RawPort
) -> None:
    sim = make_sim([9])
    port = raw_port(sim.port)
    port.write(bytes.fromhex("55 55 FE 03 1C E4"))  # POS_READ to broadcast
    assert port.read(8) == b""
    assert _values(_ask(port, BROADCAST_ID, LxCommand.ID_READ, 7)) == [(9,)]
    port.write(bytes.fromhex("55 55 FE 04 0E 01 EE"))  # ID_READ with a stray parameter
    assert port.read(7) == b""


def test_echoing_adapter_returns_the_hosts_bytes_first(
    make_sim: MakeSim, raw_port: RawPort
) -> None:
    sim = make_sim([1], echo=True)
    port = raw_port(sim.port)
    request = encode_request(1, LxCommand.POS_READ)
    raw = _ask(port, 1, LxCommand.POS_READ, 14)
    assert raw.startswith(request)
    assert _values(raw) == [(500,)]
    sim.inject(Echo(False))
    assert _ask(port, 1, LxCommand.POS_READ, 14) == bytes.fromhex("55 55 01 05 1C F4 01 E8")


def test_wrong_baud_rate_gets_no_answer(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([1])
    port = raw_port(sim.port)
    port.baudrate = 57600
    assert _ask(port, 1, LxCommand.POS_READ) == b""
    port.baudrate = 115200
    assert _values(_ask(port, 1, LxCommand.POS_READ)) == [(500,)]


def test_faults(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([1, 2, 3, 4, 5])
    port = raw_port(sim.port)
    sim.inject(Absent(1))
    sim.inject(Silent(2))
    sim.inject(BadChecksum(3))
    sim.inject(DelayReplies(4, 0.05))
    sim.inject(DropReplies(5, 1.0))
    assert _ask(port, 1, LxCommand.POS_READ) == b""
    assert _ask(port, 2, LxCommand.POS_READ) == b""
    bad = _ask(port, 3, LxCommand.POS_READ)
    assert len(bad) == 8 and parse_frames(bad).checksum_errors == 1
    start = time.monotonic()
    assert _values(_ask(port, 4, LxCommand.POS_READ)) == [(500,)]
    assert time.monotonic() - start >= 0.05
    assert _ask(port, 5, LxCommand.POS_READ) == b""
    port.write(encode_request(1, LxCommand.MOVE_TIME_WRITE, 700, 0))
    port.write(encode_request(2, LxCommand.MOVE_TIME_WRITE, 700, 0))
    time.sleep(0.3)
    assert sim.servo(1).position_units == 500, "an absent servo hears nothing"
    assert sim.servo(2).position_units == pytest.approx(700), "a silent servo still obeys"
    sim.inject(StrayBytes(b"\x55\x55\x00"))
    assert port.read(3) == b"\x55\x55\x00"
    sim.clear_faults()
    assert _values(_ask(port, 1, LxCommand.POS_READ)) == [(500,)]
    with pytest.raises(ValueError, match="probability"):
        sim.inject(DropReplies(1, 1.5))
    with pytest.raises(KeyError, match="ID 77"):
        sim.inject(Silent(77))


def test_servo_is_deaf_while_its_flash_is_written(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([1])
    port = raw_port(sim.port)
    port.write(encode_request(1, LxCommand.TEMP_MAX_LIMIT_WRITE, 70))
    assert _ask(port, 1, LxCommand.TEMP_MAX_LIMIT_READ, 7) == b""
    time.sleep(FLASH_BUSY_S)
    assert _values(_ask(port, 1, LxCommand.TEMP_MAX_LIMIT_READ, 7)) == [(70,)]


def test_over_temperature_unloads_and_refuses_moves(make_sim: MakeSim, raw_port: RawPort) -> None:
    sim = make_sim([1])
    port = raw_port(sim.port)
    port.write(encode_request(1, LxCommand.LOAD_OR_UNLOAD_WRITE, 1))
    sim.servo(1).temperature_c = 90
    assert _values(_ask(port, 1, LxCommand.TEMP_READ, 7)) == [(90,)]
    assert not sim.servo(1).loaded and sim.servo(1).error_bits == 1
    port.write(encode_request(1, LxCommand.MOVE_TIME_WRITE, 900, 0))
    time.sleep(0.05)
    assert sim.servo(1).position_units == 500


def test_eeprom_persists_across_simulator_instances(tmp_path: Path, raw_port: RawPort) -> None:
    path = tmp_path / "eeprom.json"
    with SimServoBus([1, 2], eeprom_path=path) as sim:
        port = raw_port(sim.port)
        port.write(encode_request(2, LxCommand.ID_WRITE, 12))
        time.sleep(FLASH_BUSY_S)
        port.write(encode_request(1, LxCommand.ANGLE_OFFSET_ADJUST, -20))
        port.write(encode_request(1, LxCommand.ANGLE_OFFSET_WRITE))
        time.sleep(FLASH_BUSY_S + 0.02)
        port.close()
    saved = json.loads(path.read_text())["servos"]
    assert [s["servo_id"] for s in saved] == [1, 12]
    assert saved[0]["offset"] == -20
    with SimServoBus([1, 2], eeprom_path=path) as again:
        assert again.servo(12).servo_id == 12
        assert again.servo(1).offset == -20
    with pytest.raises(ValueError, match="holds 2 servos"):
        SimServoBus([1, 2, 3], eeprom_path=path)
    path.write_text('{"servos": [{"servo_id": 1, "colour": 3}]}')
    with pytest.raises(ValueError, match="colour"):
        SimServoBus([1], eeprom_path=path)


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one"):
        SimServoBus([])
    with pytest.raises(ValueError, match=r"0\.\.253"):
        SimServoBus([254])
    with pytest.raises(ValueError, match="positions"):
        SimServoBus([1, 2], positions=[500])


def test_close_is_idempotent_and_a_closed_bus_cannot_start() -> None:
    sim = SimServoBus([1])
    sim.start()
    sim.close()
    sim.close()
    with pytest.raises(RuntimeError, match="closed"):
        sim.start()
