"""The safety stage: whatever comes in, targets leave finite, in limits, slew-bounded, and
the velocity feed-forward never drives a joint where its position was held back."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.layout import JointLimits
from firmware_host.safety import SafetyStage

LOWER = np.array([-1.0, -2.6, -0.5])
UPPER = np.array([3.5, -0.6, 0.5])
SPEED = np.array([5.0, 5.0, 2.0])
INITIAL = np.array([1.2, -2.0, 0.0])


def _stage() -> SafetyStage:
    return SafetyStage(JointLimits(LOWER, UPPER, SPEED), initial=INITIAL)


any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
# Targets near the joints' range (so that many pass untouched) or anything at all.
near = st.floats(-4.0, 4.0)
joint_value = st.one_of(near, any_float)
tick = st.tuples(
    st.lists(joint_value, min_size=3, max_size=3),
    st.lists(st.one_of(st.floats(-20.0, 20.0), any_float), min_size=3, max_size=3),
    st.one_of(st.floats(0.0, 0.05), any_float),
)


@settings(max_examples=400, deadline=None)
@given(st.lists(tick, max_size=30))
def test_any_input_sequence_keeps_targets_and_feed_forward_safe(
    ticks: list[tuple[list[float], list[float], float]],
) -> None:
    stage = _stage()
    previous = stage.last
    for raw, raw_velocity, dt in ticks:
        target, velocity = np.array(raw), np.array(raw_velocity)
        out, speed = stage.apply(target, velocity, dt)
        assert np.all(np.isfinite(out)) and np.all(np.isfinite(speed))
        assert np.all(out >= LOWER) and np.all(out <= UPPER)
        step = SPEED * (min(dt, 60.0) if np.isfinite(dt) and dt > 0 else 0.0)
        assert np.all(np.abs(out - previous) <= step + 1e-12)
        assert np.all(np.abs(speed) <= SPEED)
        # Wherever the position is not the controller's own (NaN-replaced, clamped or
        # slew-limited), no feed-forward goes with it.
        changed = ~np.isfinite(target) | (out != target)
        assert np.all(speed[changed] == 0.0)
        # Where it is, the feed-forward is the controller's, limited to max_speed, unless
        # it points out of a limit the target sits on.
        kept = ~changed & np.isfinite(velocity)
        outward = ((out >= UPPER) & (velocity > 0)) | ((out <= LOWER) & (velocity < 0))
        expected = np.where(outward, 0.0, np.clip(velocity, -SPEED, SPEED))
        np.testing.assert_array_equal(speed[kept], expected[kept])
        previous = out


def test_a_slew_limited_joint_gets_no_feed_forward() -> None:
    stage = _stage()
    out, speed = stage.apply(np.array([3.0, -2.0, 0.01]), np.array([4.0, 1.0, 0.5]), 0.01)
    assert out[0] == pytest.approx(1.25)  # held back to 5 rad/s · 10 ms
    assert speed.tolist() == [0.0, 1.0, 0.5]
    assert stage.slew_limited == 1 and stage.velocity_zeroed == 1


def test_a_non_finite_feed_forward_becomes_zero() -> None:
    stage = _stage()
    out, speed = stage.apply(INITIAL, np.array([np.nan, np.inf, -np.inf]), 0.01)
    assert out.tolist() == INITIAL.tolist()
    assert speed.tolist() == [0.0, 0.0, 0.0] and stage.velocity_zeroed == 3


def test_nan_holds_the_last_target_and_is_counted() -> None:
    stage = _stage()
    out, speed = stage.apply(np.array([np.nan, -2.0, np.inf]), np.array([1.0, 1.0, 1.0]), 0.01)
    assert out.tolist() == [1.2, -2.0, 0.0]
    assert speed.tolist() == [0.0, 1.0, 0.0]
    assert stage.nan_replaced == 2


def test_limits_clamp_before_the_slew_limit() -> None:
    stage = _stage()
    out, speed = stage.apply(np.array([10.0, -2.0, 0.0]), np.array([1.0, 0.0, 0.0]), 100.0)
    assert out[0] == 3.5 and stage.clamped == 1 and speed[0] == 0.0


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="lower < upper"):
        JointLimits(UPPER, LOWER, SPEED)
    with pytest.raises(ValueError, match="max_speed"):
        JointLimits(LOWER, UPPER, np.zeros(3))
