"""The tick's MOVE_TIME_WRITE path is the table-driven one, byte for byte (issue 13).

:class:`MoveBatch` must produce exactly ``encode_request(id, MOVE_TIME_WRITE, position,
time)`` for every servo, and :meth:`JointMap.to_units` exactly :meth:`ServoJoint.to_units`
joint by joint, for any input: beyond the limits, beyond 0–1000, on a rounding boundary,
infinite or NaN.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.lx224.joints import JointMap, ServoJoint
from drivers.lx224.protocol import (
    POSITION_MAX,
    UNIT_RAD,
    LxCommand,
    MoveBatch,
    decode_request,
    encode_request,
)
from drivers.lx224.wire import BROADCAST_ID, parse_frames

ids = st.lists(st.integers(0, BROADCAST_ID), min_size=1, max_size=20)
times = st.integers(0, 30000)


def _reference(servo_ids: list[int], positions: list[int], time_ms: int) -> bytes:
    return b"".join(
        encode_request(i, LxCommand.MOVE_TIME_WRITE, p, time_ms)
        for i, p in zip(servo_ids, positions, strict=True)
    )


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(data=st.data(), servo_ids=ids, time_ms=times)
def test_move_batch_is_byte_identical_to_the_table_encoder(
    data: st.DataObject, servo_ids: list[int], time_ms: int
) -> None:
    batch = MoveBatch(servo_ids, time_ms)
    for _ in range(3):  # the prebuilt frames are reused: every call must stand alone
        positions = data.draw(
            st.lists(st.integers(0, POSITION_MAX), min_size=len(servo_ids), max_size=len(servo_ids))
        )
        assert batch.encode(positions) == _reference(servo_ids, positions, time_ms)


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(
    data=st.data(),
    servo_ids=ids,
    bad=st.one_of(st.integers(-(2**40), -1), st.integers(POSITION_MAX + 1, 2**40)),
)
def test_out_of_range_positions_are_refused_by_both_and_change_nothing(
    data: st.DataObject, servo_ids: list[int], bad: int
) -> None:
    n = len(servo_ids)
    good = data.draw(st.lists(st.integers(0, POSITION_MAX), min_size=n, max_size=n))
    where = data.draw(st.integers(0, n - 1))
    positions = [*good[:where], bad, *good[where + 1 :]]
    batch = MoveBatch(servo_ids, 20)
    before = batch.encode(good)
    with pytest.raises(ValueError, match=f"servo {servo_ids[where]}: position = {bad} outside"):
        batch.encode(positions)
    with pytest.raises(ValueError, match=f"position = {bad} outside"):
        _reference(servo_ids, positions, 20)
    assert batch.encode(good) == before


def test_bad_batches_are_refused_with_a_clear_error() -> None:
    with pytest.raises(ValueError, match="servo ID 255"):
        MoveBatch([1, 255], 20)
    with pytest.raises(ValueError, match="time_ms = 30001"):
        MoveBatch([1], 30001)
    with pytest.raises(ValueError, match="expected 2 positions, got 3"):
        MoveBatch([1, 2], 20).encode([500, 500, 500])


@st.composite
def servo_joints(draw: st.DrawFn) -> list[ServoJoint]:
    n = draw(st.integers(1, 18))
    joints = []
    for i in range(n):
        lower = draw(st.floats(-3.0, 2.9))
        joints.append(
            ServoJoint(
                servo_id=i,
                name=f"j{i}",
                center_units=draw(st.integers(0, POSITION_MAX)),
                sign=draw(st.sampled_from([1, -1])),
                lower=lower,
                upper=draw(st.floats(lower + 1e-3, 3.0)),
            )
        )
    return joints


@functools.cache
def angles(joint: ServoJoint) -> st.SearchStrategy[float]:
    """Anything finite, and angles on and one ulp beside a half unit (where rint decides)."""
    half = st.integers(-5, POSITION_MAX + 5).map(
        lambda k: joint.sign * (k + 0.5 - joint.center_units) * UNIT_RAD
    )
    return st.one_of(
        st.floats(allow_nan=False, allow_infinity=False),
        st.floats(joint.lower - 0.1, joint.upper + 0.1),
        half,
        half.map(lambda q: math.nextafter(q, math.inf)),
        half.map(lambda q: math.nextafter(q, -math.inf)),
        st.sampled_from([joint.lower, joint.upper]),
    )


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(data=st.data(), joints=servo_joints())
def test_joint_map_units_are_the_per_joint_definition(
    data: st.DataObject, joints: list[ServoJoint]
) -> None:
    jmap = JointMap(joints, 0.02)
    for _ in range(3):
        q = [data.draw(angles(j)) for j in joints]
        want = [j.to_units(x) for j, x in zip(joints, q, strict=True)]
        assert jmap.to_units(np.array(q)) == want
        assert jmap.encode_moves(np.array(q)) == _reference(list(jmap.ids), want, 20)


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(
    joints=servo_joints(),
    where=st.integers(0, 17),
    bad=st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_non_finite_targets_are_refused_by_both(
    joints: list[ServoJoint], where: int, bad: float
) -> None:
    where %= len(joints)
    q = np.zeros(len(joints))
    q[where] = bad
    with pytest.raises(ValueError, match=rf"non-finite joint targets for \['j{where}'\]"):
        JointMap(joints, 0.02).encode_moves(q)
    with pytest.raises(ValueError, match="non-finite target"):
        joints[where].to_units(bad)


@settings(deadline=None)  # per-example wall time is no property; the bytes are
@given(data=st.data(), joints=servo_joints())
def test_moves_round_trip_within_half_a_unit(data: st.DataObject, joints: list[ServoJoint]) -> None:
    jmap = JointMap(joints, 0.02)
    q = np.array([data.draw(st.floats(j.lower, j.upper)) for j in joints])
    frames = parse_frames(jmap.encode_moves(q)).frames
    decoded = [decode_request(f) for f in frames]  # as the servos read them
    assert [m.servo_id for m in decoded if m is not None] == list(jmap.ids)
    units = np.array([m.values[0] for m in decoded if m is not None], dtype=np.float64)
    inside = (units > 0) & (units < POSITION_MAX)  # not clamped to the servo's range
    back = jmap.to_radians(units)
    assert np.all(np.abs(back - q)[inside] <= UNIT_RAD / 2 * (1 + 1e-9))
