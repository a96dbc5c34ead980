"""The socketcand server on 127.0.0.1 against python-can's own socketcand client."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest
from mitcan_rig import leg_joints

from drivers.mit_can import MitCanDriver
from drivers.mit_can.codec import pack_reply
from drivers.mit_can.models import MODELS
from sim_stub.mit_motor import SimMitMotors, SimMotorSpec
from sim_stub.socketcand import SocketcandServer

HERE = Path(__file__).resolve().parent
SPECS = [SimMotorSpec(1), SimMotorSpec(2, position=-0.5), SimMotorSpec(3, position=1.0)]


def _client(server: SocketcandServer, channel: str = "leg0") -> can.BusABC:
    return can.Bus(interface="socketcand", host="127.0.0.1", port=server.port, channel=channel)


def test_frames_cross_in_both_directions(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    client = _client(server)
    try:
        client.send(
            can.Message(
                arbitration_id=0x003, data=b"\x7f\xff\x7f\xf0\x00\x00\x07\xff", is_extended_id=False
            )
        )
        client.send(can.Message(arbitration_id=0x1ABCDEF0, data=b"\x01", is_extended_id=True))
        got = [device.recv(timeout=5.0), device.recv(timeout=5.0)]
        assert [(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in got] == [
            (0x003, b"\x7f\xff\x7f\xf0\x00\x00\x07\xff", False),
            (0x1ABCDEF0, b"\x01", True),
        ]
        reply = pack_reply(MODELS["AK80-9"], 3, 0.0, 0.0, 0.0)
        device.send(can.Message(arbitration_id=0, data=reply, is_extended_id=False))
        device.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8)))
        back = client.recv(timeout=5.0)
        assert back is not None and not back.is_extended_id
        assert (back.arbitration_id, bytes(back.data)) == (0, reply)
        error = client.recv(timeout=5.0)
        assert error is not None and error.is_error_frame and error.arbitration_id == 0x40
    finally:
        client.shutdown()
    assert server.bad_messages == 0


def test_unknown_bus_fails_the_handshake_with_its_name(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, _ = socketcand_leg0
    with pytest.raises(can.CanError, match="unknown bus can7, this server has leg0"):
        _client(server, "can7")


def test_malformed_sends_are_dropped_and_counted(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    with socket.create_connection(("127.0.0.1", server.port), timeout=5.0) as raw:
        assert raw.recv(64) == b"< hi >"
        raw.sendall(b"< open leg0 >")
        assert raw.recv(64) == b"< ok >"
        raw.sendall(b"< rawmode >")
        assert raw.recv(64) == b"< ok >"
        raw.sendall(b"< send 00G 1 1 >< send 001 9 1 2 3 4 5 6 7 8 9 >< send 001 2 1 >< bogus >")
        raw.sendall(b"< send 801 1 1 >< send 002 2 a b >")
        msg = device.recv(timeout=5.0)
        assert msg is not None and (msg.arbitration_id, bytes(msg.data)) == (2, b"\x0a\x0b")
        assert server.bad_messages == 5


def _drive_the_leg(server: SocketcandServer, sim: SimMitMotors) -> None:
    """The real driver over a socketcand client enables the leg, holds a target for
    150 ticks, reads it back and disables the motors."""
    client = _client(server)
    try:
        driver = MitCanDriver(client, leg_joints())
        driver.enable(timeout=1.0, ramp=0.02)
        target = np.array([0.1, 0.6, -1.5])
        for _ in range(150):
            now = time.monotonic()
            driver.collect(now)
            driver.send(target, np.zeros(3), now)
            time.sleep(0.003)
        time.sleep(0.02)
        driver.collect(time.monotonic())
        np.testing.assert_allclose(driver.positions, target, atol=0.05)
        assert driver.health.ok
        driver.disable(timeout=1.0)
        assert not any(sim.motor(i).in_motor_mode for i in (1, 2, 3))
    finally:
        client.shutdown()


def test_driver_over_socketcand_in_process(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    with SimMitMotors(device, SPECS) as sim:
        sim.start()
        _drive_the_leg(server, sim)


def test_a_second_process_drives_the_simulated_leg(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    with SimMitMotors(device, SPECS) as sim:
        sim.start()
        result = subprocess.run(
            [sys.executable, str(HERE / "mitcan_remote.py"), str(server.port), "leg0"],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
            cwd=HERE,
        )
        assert result.returncode == 0, result.stderr
        report = json.loads(result.stdout.strip().splitlines()[-1])
        assert all(report["responding"]) and report["ok"]
        np.testing.assert_allclose(report["positions"], [0.2, 0.8, -1.2], atol=0.05)
        assert all(sim.motor(i).frames_accepted > 50 for i in (1, 2, 3))
        assert not any(sim.motor(i).in_motor_mode for i in (1, 2, 3))


def test_motors_served_in_the_servers_thread_answer_the_driver() -> None:
    server = SocketcandServer(["leg0"])
    sim = SimMitMotors(server.bus("leg0"), SPECS)
    server.serve_motors("leg0", sim)
    with server:
        _drive_the_leg(server, sim)
    assert server.bad_messages == 0


def test_a_served_motors_delayed_reply_and_an_injected_error_frame_arrive() -> None:
    server = SocketcandServer(["leg0"])
    sim = SimMitMotors(server.bus("leg0"), SPECS)
    server.serve_motors("leg0", sim)
    with server:
        client = _client(server)
        try:
            sim.inject(2, delay=0.1)
            start = time.monotonic()
            client.send(can.Message(arbitration_id=2, data=bytes(8), is_extended_id=False))
            reply = client.recv(timeout=5.0)
            waited = time.monotonic() - start
            assert reply is not None and reply.arbitration_id == 0 and reply.data[0] == 2
            assert 0.1 <= waited < 1.0, waited  # due 0.1 s after the frame, not at a poll
            sim.inject_bus_error("error_passive")  # from this thread: the server must wake
            error = client.recv(timeout=5.0)
            assert error is not None and error.is_error_frame
        finally:
            client.shutdown()


def test_clients_of_one_bus_see_each_other_and_the_device_but_not_themselves(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    first, second = _client(server), _client(server)
    try:
        time.sleep(0.1)  # past both handshakes' grace
        first.send(can.Message(arbitration_id=0x11, data=b"\x01", is_extended_id=False))
        seen = second.recv(timeout=5.0)
        assert seen is not None and (seen.arbitration_id, bytes(seen.data)) == (0x11, b"\x01")
        got = device.recv(timeout=5.0)
        assert got is not None and got.arbitration_id == 0x11
        device.send(can.Message(arbitration_id=0x22, data=b"\x02", is_extended_id=False))
        for client in (first, second):
            back = client.recv(timeout=5.0)
            assert back is not None and back.arbitration_id == 0x22
        assert first.recv(timeout=0.2) is None  # not its own 0x11
    finally:
        first.shutdown()
        second.shutdown()


def test_a_client_that_hangs_up_leaves_the_others_served(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    server, device = socketcand_leg0
    gone, staying = _client(server), _client(server)
    try:
        gone.shutdown()
        time.sleep(0.1)
        for k in range(3):
            device.send(can.Message(arbitration_id=k, data=bytes(8), is_extended_id=False))
        assert [m.arbitration_id for m in (staying.recv(timeout=5.0) for _ in range(3))
                if m is not None] == [0, 1, 2]
        staying.send(can.Message(arbitration_id=7, data=b"", is_extended_id=False))
        msg = device.recv(timeout=5.0)
        assert msg is not None and msg.arbitration_id == 7
    finally:
        staying.shutdown()
    assert server.bad_messages == 0


def test_bad_server_arguments_are_refused_and_nothing_is_left_open() -> None:
    with pytest.raises(ValueError, match="at least one bus"):
        SocketcandServer([])
    server = SocketcandServer(["leg0"])
    try:
        with pytest.raises(ValueError, match="no bus 'leg9'; this server has leg0"):
            server.bus("leg9")
        sim = SimMitMotors(server.bus("leg0"), SPECS)
        with pytest.raises(ValueError, match="no bus 'leg9'"):
            server.serve_motors("leg9", sim)
        server.start()
        with pytest.raises(RuntimeError, match="before start"):
            server.serve_motors("leg0", sim)
    finally:
        server.close()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", server.port), timeout=1.0)
