"""The start-up bus budget (docs/ref/mit-can.md §4): worst-case frames against the bit rate."""

from __future__ import annotations

import pytest

from drivers.mit_can import check_bus_budget, frame_bits

QUADRUPED = {"leg_fl": 3, "leg_fr": 3, "leg_rl": 3, "leg_rr": 3}


def test_worst_case_frame_lengths() -> None:
    assert frame_bits(8) == 135 and frame_bits(6) == 115 and frame_bits(0) == 55
    with pytest.raises(ValueError, match="0–8 data bytes"):
        frame_bits(9)


def test_one_bus_per_leg_at_500_hz_is_accepted() -> None:
    report = check_bus_budget(QUADRUPED, rate_hz=500)
    assert [b.bus for b in report.buses] == list(QUADRUPED)
    for b in report.buses:
        assert b.frames_per_s == 3000 and b.bits_per_s == 3 * 270 * 500
        assert b.load == pytest.approx(0.405)
    assert "leg_fl: 3 motors, 3,000 frames/s, 405,000 bit/s of 1,000,000 (40.5%)" in str(report)


def test_twelve_motors_on_one_bus_at_500_hz_are_refused_with_the_numbers() -> None:
    with pytest.raises(ValueError) as info:
        check_bus_budget({"can0": 12}, rate_hz=500, bitrate=1_000_000)
    text = str(info.value)
    assert "bus 'can0': 12 motors at 500 Hz need 12,000 frames/s" in text
    assert "1,620,000 bit/s worst case, 162% of 1,000,000 bit/s" in text
    assert "limit 75%" in text


def test_only_the_overbooked_buses_are_named() -> None:
    with pytest.raises(ValueError) as info:
        check_bus_budget({"a": 3, "b": 12, "c": 9}, rate_hz=500)
    text = str(info.value)
    assert "'b'" in text and "'c'" in text and "'a'" not in text


def test_the_limit_sits_at_three_quarters_load() -> None:
    assert check_bus_budget({"can0": 12}, rate_hz=230).buses[0].load == pytest.approx(0.7452)
    with pytest.raises(ValueError, match="78%"):
        check_bus_budget({"can0": 12}, rate_hz=240)
    assert check_bus_budget({"can0": 12}, rate_hz=240, max_load=0.8).buses[0].load < 0.8


def test_short_replies_and_slower_buses() -> None:
    assert check_bus_budget({"x": 3}, 500, reply_length=6).buses[0].bits_per_s == 3 * 250 * 500
    with pytest.raises(ValueError, match="81% of 500,000 bit/s"):
        check_bus_budget({"x": 3}, 500, bitrate=500_000)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (({}, 500), "no CAN buses"),
        (({"x": 3}, 0), "rate_hz must be > 0"),
        (({"x": 3}, float("nan")), "rate_hz must be > 0"),
        (({"x": -1}, 500), "motor count must be an integer"),
        (({"x": 2.5}, 500), "motor count must be an integer"),
        (({"x": True}, 500), "motor count must be an integer"),
    ],
)
def test_bad_arguments_are_refused(args: tuple, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_bus_budget(*args)


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="bitrate must be > 0"):
        check_bus_budget(QUADRUPED, 500, bitrate=0)
    with pytest.raises(ValueError, match="reply_length must be 6 or 8"):
        check_bus_budget(QUADRUPED, 500, reply_length=7)
    with pytest.raises(ValueError, match="max_load"):
        check_bus_budget(QUADRUPED, 500, max_load=0)
