"""The CAN bus the service opens for a socketcand link sends each frame when it is written."""

from __future__ import annotations

import statistics
import time

import can

from firmware_host.buses import open_can
from firmware_host.description.model import BusDescription
from sim_stub.socketcand import SocketcandServer


def _spread_of_one_tick(server: SocketcandServer, device: can.BusABC) -> float:
    """Open the bus as the service does, write one tick's three frames (the device answers
    none of them), and return how far apart they reached the device."""
    bus = open_can(BusDescription(
        name="leg0", type="mit_can", interface="socketcand", channel="leg0",
        options=(("host", "127.0.0.1"), ("port", server.port)),
    ))
    try:
        for can_id in (1, 2, 3):
            bus.send(can.Message(arbitration_id=can_id, data=bytes(8), is_extended_id=False))
        arrivals = []
        for _ in range(3):
            assert device.recv(timeout=5.0) is not None
            arrivals.append(time.monotonic())
        return arrivals[-1] - arrivals[0]
    finally:
        bus.shutdown()


def test_a_ticks_frames_are_not_held_back_for_acknowledgements(
    socketcand_leg0: tuple[SocketcandServer, can.BusABC],
) -> None:
    # With Nagle's algorithm the second frame waits for the first one's ACK, which the
    # server's kernel delays by 40 ms or more once the handshake has made the link
    # interactive; written at once, the three frames arrive together.
    spreads = [_spread_of_one_tick(*socketcand_leg0) for _ in range(5)]
    assert statistics.median(spreads) < 0.020, [round(s * 1000, 1) for s in spreads]
