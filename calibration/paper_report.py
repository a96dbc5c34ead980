"""``gaitd bench paper``: the paper's experiments in the twin as a markdown report.

:func:`write_report` runs :mod:`calibration.paper`'s experiments (full length, or short
for CI with ``quick``), draws :mod:`calibration.paper_figures` into the output directory
and writes ``report.md``: tables of what the twin shows beside what the paper reports,
and a list of where they agree and where they do not, derived from the numbers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from calibration import paper, paper_figures
from calibration.paper import CONTROLLERS, PAPER_FOOTFALLS, SIX_GAITS, WalkOutcome


@dataclass(frozen=True)
class ExperimentDurations:
    """Seconds of simulated time per run of each experiment."""

    gaits: float
    transition: float  # per gait segment
    slope: float
    compare: float
    settle: float  # start-up skipped before attitude ranges are taken


FULL = ExperimentDurations(gaits=8.0, transition=12.0, slope=40.0, compare=30.0, settle=5.0)
QUICK = ExperimentDurations(gaits=3.0, transition=4.0, slope=6.0, compare=5.0, settle=1.0)

# §5.4, Fig. 20-24 (walk, gallop): pitch range, roll range [rad], speed [m/s].
PAPER_COMPARISON = {
    ("walk", "Matsuoka-CPG"): ("−0.044…0.011", "−0.081…0.080", "0.073", "decreases steadily"),
    ("walk", "GD-CPG"): ("−0.027…0.012", "−0.069…0.063", "0.096", "≈ −0.13 throughout"),
    ("walk", "RG-CPG"): ("−0.011…0.008", "−0.027…0.028", "0.132", "−0.13, then → 0"),
    ("gallop", "Matsuoka-CPG"): ("−0.134…0.130", "−0.015…0.011", "0.194", "≈ −0.75"),
    ("gallop", "GD-CPG"): ("−0.720…−0.150", "−0.008…0.004", "—", "≈ 0.8"),
    ("gallop", "RG-CPG"): ("−0.165…0.080", "−0.010…0.007", "0.437 ¹", "≈ 0"),
}
PAPER_FITNESS_GAIN = {"walk": (87.9, 49.24), "gallop": (228.36, 609.68)}  # RG over M, GD [%]


def _f(value: float, digits: int = 3) -> str:
    if math.isnan(value):
        return "—"
    if math.isinf(value):
        return "fell" if value < 0 else "∞"
    return f"{value:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _save(fig: Figure, path: Path) -> str:
    """Write a figure; its file name, as the report links it."""
    return paper_figures.save(fig, path).name


def _gaits(d: ExperimentDurations, out: Path, notes: list[str]) -> tuple[str, list[str]]:
    runs = paper.gait_runs(d.gaits)
    figures = [_save(paper_figures.gait_diagrams(runs, [g for r, g in SIX_GAITS if r == robot]),
                     out / name)
               for robot, name in (("quadruped", "fig12_quadruped_gaits.png"),
                                   ("hexapod", "fig15_hexapod_gaits.png"))]
    rows, wrong = [], []
    for robot, gait in SIX_GAITS:
        run = runs[gait]
        groups = paper.footfalls(run, paper.period_of(robot, gait))
        match = paper.same_cycle(groups, PAPER_FOOTFALLS[gait])
        if not match:
            wrong.append(gait)
        rows.append([robot, gait, paper.format_footfalls(groups, run.layout.leg_names),
                     PAPER_FOOTFALLS[gait], "yes" if match else "**no**",
                     _f(float(run.forward_speed[0])),
                     _f(float(run.pitch[0].max() - run.pitch[0].min())),
                     _f(float(run.roll[0].max() - run.roll[0].min())),
                     "**yes**" if run.fell[0] else "no"])
    notes.append("Footfall order: all six gaits touch down in the paper's sequence." if not wrong
                 else f"Footfall order differs from the paper for: {', '.join(wrong)}.")
    fell = [g for _, g in SIX_GAITS if runs[g].fell[0]]
    if fell:
        notes.append(f"Without feedback the twin falls in: {', '.join(fell)} "
                     f"(within {d.gaits:g} s).")
    table = _table(["robot", "gait", "footfalls (twin)", "footfalls (paper §5.1)", "match",
                    "speed [m/s]", "pitch p-p [rad]", "roll p-p [rad]", "fell"], rows)
    return table, figures


def _transition(d: ExperimentDurations, out: Path, notes: list[str]) -> tuple[str, list[str]]:
    results = {label: paper.transition_run(d.transition, feedback)
               for label, feedback in (("GD-CPG", False), ("RG-CPG", True))}
    figure = _save(paper_figures.transition({k: r for k, (r, _) in results.items()},
                                            [s.at for s in next(iter(results.values()))[1]]),
                   out / "fig13_transition.png")
    paper_pitch = {"trot": "0.08", "gallop": "0.43"}
    rows = []
    for label, (run, switches) in results.items():
        fell_at = run.fell_at(0)
        for s in switches:
            down = not math.isnan(fell_at) and fell_at <= s.at + s.window
            gone = not math.isnan(fell_at) and fell_at <= s.at  # already lying down
            measures = ["—", "—", "—", "—"] if gone else [
                _f(s.target_settles, 2), _f(s.twin_settles, 2), _f(s.twin_steady, 2),
                _f(s.pitch_excursion)]
            rows.append([f"{s.before} → {s.after}", label, *measures, "≈ 2",
                         paper_pitch[s.after],
                         f"**at {fell_at:.1f} s**" if down else "no"])
        if not math.isnan(fell_at):
            notes.append(f"Transition, {label}: the twin fell at t = {fell_at:.1f} s "
                         f"(switches at {', '.join(f'{s.at:g}' for s in switches)} s); "
                         f"the paper's robot completes all three gaits.")
    table = _table(["switch", "controller", "commanded thighs periodic after [s]",
                    "twin thighs periodic after [s]",
                    "twin thighs as steady as the new gait after [s]",
                    f"pitch p-p in {next(iter(results.values()))[1][0].window:g} s [rad]",
                    "paper: settles [s]", "paper: pitch [rad]", "fell"], rows)
    return table, [figure]


def _slope(d: ExperimentDurations, out: Path, notes: list[str]) -> tuple[str, list[str]]:
    results = paper.slope_runs(d.slope)
    figure = _save(paper_figures.slope({g: r for g, (r, _) in results.items()}),
                   out / "fig19_slope.png")
    rows = []
    for gait, (_, crossings) in results.items():
        for c in crossings:
            rows.append([gait, c.label, "yes" if c.crossed else "no",
                         "**yes**" if c.fell else "no", _f(c.farthest, 2),
                         _f(c.flat_pitch), _f(c.up_pitch), _f(c.down_pitch),
                         _f(c.time_to_cross, 1)])
            if c.label == "RG-CPG" and not c.crossed:
                notes.append(f"Slope, {gait} RG-CPG: the twin did not cross the device in "
                             f"{d.slope:g} s (farthest trunk x {c.farthest:.2f} m"
                             f"{', fell' if c.fell else ''}); the paper crosses it in both "
                             f"gaits.")
            if c.label == "RG-CPG" and not math.isnan(c.up_pitch):
                sign = "nose up (pitch < 0) as in the paper" if c.up_pitch < c.flat_pitch \
                    else "not nose up, unlike the paper"
                notes.append(f"Slope, {gait}: on the up-ramp the trunk pitches {sign}.")
    table = _table(["gait (Table V)", "controller", "crossed", "fell", "farthest x [m]",
                    "pitch before [rad]", "pitch up-ramp [rad]", "pitch down-ramp [rad]",
                    "time to cross [s]"], rows)
    return table, [figure]


def _comparison(d: ExperimentDurations, out: Path, notes: list[str]) -> tuple[str, list[str]]:
    results = paper.comparison_runs(d.compare, d.settle)
    runs = {g: r for g, (r, _) in results.items()}
    scores = {g: [a[c].fitness for c in CONTROLLERS] for g, (_, a) in results.items()}
    figures = [_save(paper_figures.attitude(runs), out / "fig20_21_pitch_roll.png"),
               _save(paper_figures.yaw(runs), out / "fig22_yaw.png"),
               _save(paper_figures.speed(runs), out / "fig23_speed.png"),
               _save(paper_figures.fitness_bars(scores), out / "fig24_fitness.png")]
    rows = []
    for gait, (_, att) in results.items():
        for name in CONTROLLERS:
            a = att[name]
            ref = PAPER_COMPARISON[(gait, name)]
            rows.append([gait, name, f"{_f(a.pitch[0])}…{_f(a.pitch[1])}",
                         f"{_f(a.roll[0])}…{_f(a.roll[1])}", _f(a.yaw_end), _f(a.speed),
                         _f(a.fitness, 4) + (f" at {a.fell_at:.1f} s" if a.fell else ""),
                         ref[0], ref[1], ref[2], ref[3]])
        notes += _compare_notes(gait, att)
    table = _table(["gait", "controller", "pitch [rad]", "roll [rad]", "yaw at end [rad]",
                    "speed [m/s]", "fitness Eq. 18", "paper pitch", "paper roll",
                    "paper speed", "paper yaw"], rows)
    return table, figures


def _compare_notes(gait: str, att: dict[str, WalkOutcome]) -> list[str]:
    m, gd, rg = (att[c] for c in CONTROLLERS)
    notes = []
    for label, a in att.items():
        if a.fell:
            notes.append(f"{gait}, {label}: the twin fell at {a.fell_at:.1f} s (its ranges "
                         f"and yaw are taken up to then); the paper's robot does not fall.")

    def span(r: tuple[float, float]) -> float:
        return r[1] - r[0]

    for name in ("pitch", "roll"):
        ranges = {k: span(getattr(v, name)) for k, v in att.items()}
        if max(ranges.values()) < 1e-6:
            notes.append(f"{gait} {name}: exactly 0 under every controller — the twin is "
                         f"left-right symmetric and this gait moves left and right legs "
                         f"together, so nothing breaks the symmetry (the paper's robot "
                         f"{name}s by up to {PAPER_COMPARISON[(gait, 'Matsuoka-CPG')][1]} "
                         f"rad).")
            continue
        best = min(ranges, key=lambda k: ranges[k])
        notes.append(f"{gait} {name} range: narrowest under {best} "
                     f"({', '.join(f'{k} {v:.3f}' for k, v in ranges.items())} rad)"
                     + ("; the paper has RG-CPG narrowest too." if best == "RG-CPG"
                        else "; the paper has RG-CPG narrowest."))
    order = sorted(att, key=lambda k: att[k].speed, reverse=True)
    notes.append(f"{gait} speed order: {' > '.join(order)} (paper: RG-CPG > GD-CPG > "
                 f"Matsuoka-CPG).")
    gain_m, gain_gd = PAPER_FITNESS_GAIN[gait]
    if all(math.isfinite(a.fitness) and a.fitness > 0 for a in (m, gd, rg)):
        notes.append(f"{gait} fitness: RG-CPG {100 * (rg.fitness / m.fitness - 1):+.0f} % "
                     f"vs Matsuoka, {100 * (rg.fitness / gd.fitness - 1):+.0f} % vs GD "
                     f"(paper +{gain_m} %, +{gain_gd} %).")
    return notes


def write_report(out: Path, quick: bool) -> tuple[Path, str]:
    """Run everything, write ``out``/report.md and its figures; return the report's path
    and its tables as printed text."""
    out.mkdir(parents=True, exist_ok=True)
    d = QUICK if quick else FULL
    start = time.perf_counter()
    notes: list[str] = []
    sections = []
    for title, make in (("Gaits (Fig. 12, 15)", _gaits),
                        ("Walk → trot → gallop (Fig. 13)", _transition),
                        ("Slope device (Fig. 17, 19)", _slope),
                        ("Matsuoka vs GD vs RG (Fig. 20–24)", _comparison)):
        table, figures = make(d, out, notes)
        sections.append((title, table, figures))
    wall = time.perf_counter() - start
    mode = "quick (CI) run: short episodes, numbers indicative only" if quick else "full run"
    lines = ["# gaitd bench paper — the paper's experiments in the MuJoCo twin", "",
             f"{mode}; simulated {d.gaits:g} s per gait, {d.transition:g} s per transition "
             f"segment, {d.slope:g} s on the slope, {d.compare:g} s per comparison run "
             f"(ranges after {d.settle:g} s); {wall:.0f} s wall.", ""]
    printed = []
    for title, table, figures in sections:
        lines += [f"## {title}", "", table, ""]
        lines += [f"![{f}]({f})" for f in figures] + [""]
        printed += [f"## {title}", table, ""]
    lines += ["¹ §5.4's gallop speed sentence is garbled in the paper; 0.437 m/s is most "
              "likely RG-CPG's.", "", "## Twin vs paper", ""]
    lines += [f"- {n}" for n in notes] + [""]
    report = out / "report.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    return report, "\n".join(printed + ["## Twin vs paper"] + [f"- {n}" for n in notes])
