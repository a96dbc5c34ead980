"""The safety stage: whatever comes in, targets leave finite, in limits, slew-bounded."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_host.safety import SafetyStage

LOWER = np.array([-1.0, -2.6, -0.5])
UPPER = np.array([3.5, -0.6, 0.5])
SPEED = np.array([5.0, 5.0, 2.0])


def _stage() -> SafetyStage:
    return SafetyStage(LOWER, UPPER, SPEED, initial=np.array([1.2, -2.0, 0.0]))


any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.lists(any_float, min_size=3, max_size=3), any_float), max_size=30))
def test_any_input_sequence_keeps_targets_safe(ticks: list[tuple[list[float], float]]) -> None:
    stage = _stage()
    previous = stage.last
    for raw, dt in ticks:
        out = stage.apply(np.array(raw), dt)
        assert np.all(np.isfinite(out))
        assert np.all(out >= LOWER) and np.all(out <= UPPER)
        step = SPEED * (min(dt, 60.0) if np.isfinite(dt) and dt > 0 else 0.0)
        assert np.all(np.abs(out - previous) <= step + 1e-12)
        previous = out


def test_nan_holds_the_last_target_and_is_counted() -> None:
    stage = _stage()
    out = stage.apply(np.array([np.nan, -2.0, np.inf]), 0.01)
    assert out.tolist() == [1.2, -2.0, 0.0]
    assert stage.nan_replaced == 2


def test_limits_clamp_before_the_slew_limit() -> None:
    stage = _stage()
    out = stage.apply(np.array([10.0, -2.0, 0.0]), 100.0)
    assert out[0] == 3.5 and stage.clamped == 1


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="lower < upper"):
        SafetyStage(UPPER, LOWER, SPEED, initial=np.zeros(3))
    with pytest.raises(ValueError, match="max_speed"):
        SafetyStage(LOWER, UPPER, np.zeros(3), initial=np.zeros(3))
