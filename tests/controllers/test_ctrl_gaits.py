"""Gait presets: sources, the paper's numbers, and footfall order measured on the outputs."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from ctrl_helpers import period_of, rotate_to, run, touchdown_groups

from controllers.gaits import HEXAPOD_GAITS, QUADRUPED_GAITS, GaitPreset, gaits_for
from controllers.layout import LegSpec, RobotLayout, hexapod_layout, quadruped_layout
from controllers.locomotion import GaitCommand

# The footfall sequences of §5.1 and §6, starting at the group containing FL.
SEQUENCES = {
    "walk": [{"FL"}, {"RR"}, {"FR"}, {"RL"}],
    "trot": [{"FL", "RR"}, {"FR", "RL"}],
    "gallop": [{"FL", "FR"}, {"RL", "RR"}],
    "tripod": [{"FL", "RL", "MR"}, {"FR", "RR", "ML"}],
    "tetrapod": [{"FL", "MR"}, {"ML", "RR"}, {"RL", "FR"}],
    "wave": [{"FL"}, {"ML"}, {"RL"}, {"FR"}, {"MR"}, {"RR"}],
}
ALL = [(QUADRUPED_GAITS, name) for name in QUADRUPED_GAITS] + [
    (HEXAPOD_GAITS, name) for name in HEXAPOD_GAITS]


@pytest.mark.parametrize("family, name", ALL, ids=[n for _, n in ALL])
def test_footfall_order_and_grouping(family: dict[str, GaitPreset], name: str) -> None:
    layout = quadruped_layout() if family is QUADRUPED_GAITS else hexapod_layout()
    preset = family[name]
    period = period_of(preset)
    result = run(layout, [(2.0 + 1.5 * period, GaitCommand(name))], 0.002)
    groups = rotate_to(touchdown_groups(result, period), "FL")
    assert groups == SEQUENCES[name.split("-", maxsplit=1)[0]]


@pytest.mark.parametrize("preset", list(QUADRUPED_GAITS.values()) + list(HEXAPOD_GAITS.values()),
                         ids=lambda p: p.name)
def test_every_preset_names_its_table(preset: GaitPreset) -> None:
    assert preset.source.startswith("Table ")
    assert preset.step_length == 0.05


def test_the_papers_numbers() -> None:
    walk, trot, gallop = (QUADRUPED_GAITS[g] for g in ("walk", "trot", "gallop"))
    assert (walk.omega, walk.thigh, walk.a) == (math.pi / 20, 1.05, 2.0)  # Table I
    assert (trot.omega, trot.thigh) == (math.pi / 22.5, 2.55)
    assert (gallop.gains.kp, gallop.gains.kr) == (0.93, 0.39)  # IV (k_y: controllers.gaits)
    assert QUADRUPED_GAITS["trot-slope"].a == 2.4  # Table V
    assert QUADRUPED_GAITS["walk-robot"].thigh == 1.575  # Table IX
    tripod, tetrapod, wave = (HEXAPOD_GAITS[g] for g in ("tripod", "tetrapod", "wave"))
    assert tripod.omega == math.pi / 10 and tripod.thigh == 5.5  # Table XI
    assert tetrapod.duty == pytest.approx(2 / 3) and wave.duty == pytest.approx(5 / 6)
    assert tetrapod.lag("RL") == pytest.approx(4 * math.pi / 3)  # "4π/2" read as thirds
    assert walk.frequency_hz == pytest.approx(0.5)  # π/20 rad per 0.05 s step


@pytest.mark.parametrize("field, value, match", [
    ("duty", 1.0, "duty must be in"),
    ("thigh", -1.0, "thigh must be ≥ 0"),
    ("mu", 0.0, "mu must be > 0"),
    ("omega", math.nan, "omega must be a finite number"),
    ("phase_offsets", (("FL", 0.0), ("FL", 1.0)), "must name each leg once"),
])
def test_bad_presets_are_refused(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        replace(QUADRUPED_GAITS["walk"], **{field: value})  # type: ignore[arg-type]


def test_gaits_for_picks_the_family_by_legs() -> None:
    assert set(gaits_for(quadruped_layout())) == set(QUADRUPED_GAITS)
    assert set(gaits_for(hexapod_layout())) == set(HEXAPOD_GAITS)
    quad = quadruped_layout()
    odd = RobotLayout((*quad.legs[:3], LegSpec("XX", "right", "rear")),
                      tuple(replace(j, leg="XX", name=j.name.replace("RR", "XX"))
                            if j.leg == "RR" else j for j in quad.joints))
    with pytest.raises(ValueError, match="no shipped gait presets"):
        gaits_for(odd)
    with pytest.raises(ValueError, match="has no leg"):
        QUADRUPED_GAITS["walk"].lag("ML")
