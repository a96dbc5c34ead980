"""Thigh–knee (Eq. 5) and knee–ankle (Eq. 6) mappings, on their own and inside the robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ctrl_helpers import period_of, run

from controllers.gaits import HEXAPOD_GAITS, gaits_for
from controllers.layout import hexapod_layout, quadruped_layout
from controllers.locomotion import GaitCommand
from controllers.mapping import BLOCKS, FEED, joint_matrix, knee_ankle, thigh_knee

W = np.linspace(-math.pi / 2, 3 * math.pi / 2, 2001)


def half_wave(cos_w: np.ndarray) -> np.ndarray:
    """min(cos w, 0)², the form the pipeline computes (controllers.mapping docstring)."""
    low = np.minimum(cos_w, 0.0)
    return low * low


@pytest.mark.parametrize("A_h, A_k", [(0.275, 0.25), (1.0, 2.0), (0.1, 0.1)])
def test_half_wave_is_eq5_as_printed(A_h: float, A_k: float) -> None:
    theta_h, theta_h_rate = A_h * np.sin(W), A_h * np.cos(W)
    printed = thigh_knee(theta_h, theta_h_rate, np.full_like(W, A_h), np.full_like(W, A_k))
    assert np.abs(printed - A_k * half_wave(np.cos(W))).max() < 1e-12


def test_eq5_identities() -> None:
    knee = 0.25 * half_wave(np.cos(W))
    assert knee[np.argmin(np.abs(W - math.pi))] == pytest.approx(0.25)  # mid-swing
    assert np.all(knee[np.cos(W) > 0] == 0.0)  # support: knee at rest
    assert np.abs(np.diff(knee)).max() < 1e-3  # continuous, zero slope at the ends
    ankle = knee_ankle(knee, np.full_like(W, 0.25), np.full_like(W, 0.125))
    assert np.allclose(ankle[knee > 0] / knee[knee > 0], 0.5)


def test_mappings_inside_the_hexapod_pipeline() -> None:
    layout = hexapod_layout()
    preset = HEXAPOD_GAITS["wave"]
    dt = 0.001
    result = run(layout, [(4.0 + period_of(preset), GaitCommand("wave"))], dt)
    last = round(period_of(preset) / dt)
    thigh, thigh_rate = (s[-last:] for s in result.signal("thigh"))
    knee, _ = (s[-last:] for s in result.signal("knee"))
    ankle, _ = (s[-last:] for s in result.signal("ankle"))
    assert np.all(knee[thigh_rate > 1e-9] == 0.0)  # support (thigh rising): knee still
    assert knee.max() == pytest.approx(preset.knee, abs=1e-4)  # A_k at mid-swing
    mid_swing = np.argmax(knee, axis=0)
    amplitude = preset.thigh * 0.05  # R in CPG units × thigh scale
    assert np.abs(thigh[mid_swing, range(6)]).max() < 0.01 * amplitude  # θ_h = 0 there
    assert np.abs(np.diff(knee, axis=0)).max() < 5.8 * dt  # continuous within servo speed
    lifted = knee > 1e-6
    assert np.allclose(ankle[lifted] / knee[lifted], preset.ankle / preset.knee)


def test_joint_matrix_holds_hips_and_counter_rotates_the_knee() -> None:
    layout = quadruped_layout()
    g = joint_matrix(layout)
    n, nj = len(layout.legs), len(layout.joints)
    for j, joint in enumerate(layout.joints):
        assert g[-1, j] == joint.neutral
        if joint.role == "hip":
            assert np.count_nonzero(g[:-1, j]) == 0 and np.count_nonzero(g[:, nj + j]) == 0
    fl = layout.leg_index("FL")
    names = layout.joint_names
    thigh, knee = names.index("FL_thigh"), names.index("FL_knee")
    feed_row = g[FEED * n + fl, :nj]
    assert feed_row[thigh] == 1.0
    assert feed_row[knee] == -1.0  # Eq. 13: the knee turns back by what the thigh turned
    weights = np.arange(1.0, 9.0).reshape(2, 4)  # shared gains fold into pitch, roll rows
    folded = joint_matrix(layout, weights)[BLOCKS * n: BLOCKS * n + 3, :nj]
    assert np.array_equal(folded[:2, thigh], weights[:, fl])
    assert np.array_equal(folded[:2, knee], -weights[:, fl])
    assert not folded[2].any()  # the yaw error has no additive weight: it acts on the stride
    assert gaits_for(layout)  # the layout has presets
