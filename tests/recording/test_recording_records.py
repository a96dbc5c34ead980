"""The loop-to-recorder wire format (records.py): exact round trips, clear refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from firmware_host.recording.records import (
    FRAME,
    Kind,
    RecordLayout,
    TickCodec,
    json_frame,
    log_level,
)

LAYOUT = RecordLayout("r1", ("a", "b", "c", "d"), ("L", "R"))


def _arrays(rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {"target": rng.normal(size=4), "measured": rng.normal(size=4),
            "phase": rng.normal(size=2), "amplitude": rng.normal(size=2),
            "offset": rng.normal(size=2), "feed": rng.normal(size=2),
            "support": np.array([True, False])}


def _pack(codec: TickCodec, arrays: dict[str, np.ndarray], attitude: object = (0.1, -0.2, 3.0),
          stale: bool = False) -> bytes:
    return codec.pack(7, 0.014, 0.002, 55.5, 3, attitude, stale, arrays["target"],  # type: ignore[arg-type]
                      arrays["measured"], arrays["phase"], arrays["amplitude"],
                      arrays["offset"], arrays["feed"], arrays["support"], 0.75)


def test_tick_round_trip_is_bit_exact() -> None:
    codec = TickCodec(LAYOUT)
    arrays = _arrays(np.random.default_rng(1))
    arrays["measured"][2] = math.nan
    frame = _pack(codec, arrays)
    length, kind = FRAME.unpack_from(frame)
    assert (length, kind, len(frame)) == (codec.payload_size, Kind.TICK, codec.frame_size)
    sample = codec.unpack(frame[FRAME.size:])
    assert (sample.tick, sample.t, sample.dt, sample.lateness_us, sample.dropped) == (
        7, 0.014, 0.002, 55.5, 3)
    assert sample.attitude == (0.1, -0.2, 3.0) and sample.stale is False
    for name in ("target", "phase", "amplitude", "offset", "feed"):
        assert getattr(sample, name) == arrays[name].tolist(), name
    assert math.isnan(sample.measured[2])
    assert sample.measured[:2] == arrays["measured"][:2].tolist()
    assert sample.support == [True, False] and sample.duty == 0.75


def test_no_attitude_and_stale_flag_survive() -> None:
    codec = TickCodec(LAYOUT)
    sample = codec.unpack(_pack(codec, _arrays(np.random.default_rng(2)), None, True)[FRAME.size:])
    assert sample.attitude is None and sample.stale is True


def test_batch_axis_of_one_and_other_dtypes_are_accepted() -> None:
    codec = TickCodec(LAYOUT)
    arrays = _arrays(np.random.default_rng(3))
    flat = _pack(codec, arrays)
    batched = {k: v.reshape(1, -1) for k, v in arrays.items()}
    assert _pack(codec, batched) == flat
    as_lists = {k: v.tolist() for k, v in arrays.items()}
    assert _pack(codec, as_lists) == flat  # type: ignore[arg-type]


@pytest.mark.parametrize("field,size", [("target", 3), ("measured", 5), ("phase", 1),
                                        ("feed", 4), ("support", 3)])
def test_wrong_sizes_are_refused_naming_the_field(field: str, size: int) -> None:
    codec = TickCodec(LAYOUT)
    arrays = _arrays(np.random.default_rng(4))
    arrays[field] = np.zeros(size, dtype=arrays[field].dtype)
    with pytest.raises(ValueError, match=f"{field} has {size} values"):
        _pack(codec, arrays)


@pytest.mark.parametrize("kwargs,match", [
    ({"robot_id": "", "joint_names": ("a",), "leg_names": ("L",)}, "robot_id"),
    ({"robot_id": "r", "joint_names": (), "leg_names": ("L",)}, "joint_names"),
    ({"robot_id": "r", "joint_names": ("a", "a"), "leg_names": ("L",)}, "unique"),
    ({"robot_id": "r", "joint_names": ("a",), "leg_names": ("L", "")}, "leg_names"),
])
def test_bad_layouts_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RecordLayout(**kwargs)  # type: ignore[arg-type]


def test_layout_takes_lists_as_tuples() -> None:
    layout = RecordLayout("r", ["a", "b"], ["L"])  # type: ignore[arg-type]
    assert layout.joint_names == ("a", "b") and hash(layout)


def test_json_frames_carry_numpy_values_and_write_nan_as_null() -> None:
    frame = json_frame(Kind.COMMAND, {"speed": np.float64(0.5), "v": np.arange(2),
                                      "bad": math.nan, "deep": [{"x": math.inf}]})
    length, kind = FRAME.unpack_from(frame)
    assert kind == Kind.COMMAND and length == len(frame) - FRAME.size
    assert json.loads(frame[FRAME.size:]) == {"speed": 0.5, "v": [0, 1], "bad": None,
                                              "deep": [{"x": None}]}


@pytest.mark.parametrize("level,number", [("debug", 1), ("INFO", 2), ("warning", 3),
                                          ("error", 4), ("fatal", 5), (0, 0), (5, 5)])
def test_log_levels(level: int | str, number: int) -> None:
    assert log_level(level) == number


@pytest.mark.parametrize("level", ["loud", 6, -1, True, 2.0])
def test_bad_log_levels_are_refused(level: object) -> None:
    with pytest.raises(ValueError, match="log level"):
        log_level(level)  # type: ignore[arg-type]
