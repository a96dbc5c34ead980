"""Mounting rotation: a sensor turned or flipped on the body still gives the body's attitude."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from drivers.imu.mounting import Mounting, euler, mounting_matrix, rotation

ANGLE = st.floats(-math.pi, math.pi, allow_nan=False)
PITCH = st.floats(-1.5, 1.5, allow_nan=False)


def _close(a: tuple[float, ...], b: tuple[float, ...], tol: float = 1e-9) -> bool:
    return all(abs(math.remainder(x - y, math.tau)) <= tol for x, y in zip(a, b, strict=True))


def test_rotation_matrix_is_z_then_y_then_x() -> None:
    # A pure pitch of +90° (nose down in x forward / z up) sends body x to world −z.
    m = np.array(rotation(0.0, math.pi / 2, 0.0))
    assert m @ np.array([1.0, 0.0, 0.0]) == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)
    # Yaw +90° sends x to y (a left turn); roll +90° sends y to z (left side up).
    assert np.array(rotation(0.0, 0.0, math.pi / 2)) @ [1, 0, 0] == pytest.approx([0, 1, 0])
    assert np.array(rotation(math.pi / 2, 0.0, 0.0)) @ [0, 1, 0] == pytest.approx([0, 0, 1])


@settings(max_examples=200, deadline=None)
@given(roll=ANGLE, pitch=PITCH, yaw=ANGLE)
def test_euler_inverts_rotation(roll: float, pitch: float, yaw: float) -> None:
    assert _close(euler(rotation(roll, pitch, yaw)), (roll, pitch, yaw), 1e-9)


@pytest.mark.parametrize("short", [1e-4, 1.2e-7, 1e-10])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_euler_is_exact_right_up_to_the_gimbal_lock(short: float, sign: float) -> None:
    # Within 1.4e-6 rad of ±90° the angles once snapped to the lock and lost the rest.
    pitch = sign * (math.pi / 2 - short)
    assert _close(euler(rotation(0.3, pitch, -0.7)), (0.3, pitch, -0.7), 1e-9)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_gimbal_lock_still_gives_the_same_rotation(pitch: float) -> None:
    m = rotation(0.4, pitch, -1.1)
    r, p, y = euler(m)
    assert p == pytest.approx(pitch)
    assert np.array(rotation(r, p, y)) == pytest.approx(np.array(m), abs=1e-9)


def test_sensor_yawed_90_degrees_reports_body_pitch_as_its_roll() -> None:
    # The board's x axis points along body y (left). A nose-down body pitch is then a
    # rotation about the board's own x axis: the board reports roll 0.3, yaw 90°.
    mounted = Mounting((0.0, 0.0, math.pi / 2))
    body = mounted.body_attitude(0.3, 0.0, math.pi / 2)
    assert _close(body, (0.0, 0.3, 0.0))
    # Subtracting the mounting angles instead would have said "roll 0.3": wrong.
    assert _close(mounted.sensor_attitude(0.0, 0.3, 0.0), (0.3, 0.0, math.pi / 2))


@pytest.mark.parametrize("spec", [(math.pi, 0.0, 0.0), [[1, 0, 0], [0, -1, 0], [0, 0, -1]]])
def test_sensor_upside_down_gives_the_body_roll_and_pitch(spec: object) -> None:
    mounted = Mounting(spec)  # type: ignore[arg-type]
    # Body level: the flipped board reports roll ±180°.
    assert _close(mounted.body_attitude(math.pi, 0.0, 0.0), (0.0, 0.0, 0.0))
    # Body rolled +0.2 (left side up): the board is at 180° + 0.2.
    assert _close(mounted.body_attitude(-(math.pi - 0.2), 0.0, 0.0), (0.2, 0.0, 0.0))
    # Body pitched +0.3 (nose down): the board's x axis, still forward, tips the same way.
    assert _close(mounted.body_attitude(math.pi, 0.3, 0.0), (0.0, 0.3, 0.0))
    # Body yawed +1: the board, z down, still measures yaw about world z.
    assert _close(mounted.body_attitude(math.pi, 0.0, 1.0), (0.0, 0.0, 1.0))


def test_matrix_and_angles_describe_the_same_mounting() -> None:
    angles = (0.1, -0.7, 2.0)
    assert np.array(mounting_matrix(np.array(rotation(*angles)))) == pytest.approx(
        np.array(mounting_matrix(angles))
    )


@settings(max_examples=200, deadline=None)
@given(
    body=st.tuples(ANGLE, PITCH, ANGLE),
    mount=st.tuples(ANGLE, st.floats(-math.pi / 2, math.pi / 2), ANGLE),
)
# A sensor pitched 1.2e-7 rad short of 90°: the pitch must not snap to 90° (it once did).
@example(body=(0.0, 1.192092896e-07, 0.0), mount=(0.0, math.pi / 2, 0.0))
def test_sensor_then_body_attitude_is_the_body(
    body: tuple[float, float, float], mount: tuple[float, float, float]
) -> None:
    mounted = Mounting(mount)
    recovered = mounted.body_attitude(*mounted.sensor_attitude(*body))
    # Compare rotations, not angles: near pitch ±90° the angles are not unique.
    assert np.array(rotation(*recovered)) == pytest.approx(np.array(rotation(*body)), abs=1e-9)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ((0.0, 0.0), "shape"),
        ([[1, 0], [0, 1]], "shape"),
        ("flat", "roll, pitch, yaw"),
        ((0.0, math.nan, 0.0), "non-finite"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 2]], "not orthonormal"),
        ([[1, 0, 0], [0, 0.8, 0], [0, 0, 1]], "not orthonormal"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "reflection"),
    ],
)
def test_bad_mountings_are_refused_clearly(spec: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Mounting(spec)  # type: ignore[arg-type]
