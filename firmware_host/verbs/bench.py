"""``gaitd bench``: experiments in the twin. ``paper``: the paper's simulations, as a
report; ``push``: beyond the paper, RG-CPG on rough ground pushed sideways."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from calibration.paper_report import write_report
from calibration.push_rough import FULL, GAITS, QUICK, push_gait, push_table
from firmware_host.verbs import bench_heading


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="reproduce the paper's experiments in the MuJoCo twin",
        description="Benchmarks that run in the physics twin.",
    )
    tasks = parser.add_subparsers(dest="bench", metavar="BENCH", required=True)
    paper = tasks.add_parser(
        "paper",
        help="the paper's simulations (§5.1-5.4) as a markdown report with figures",
        description=(
            "Run the paper's simulation experiments in the MuJoCo twin and write "
            "DIR/report.md with its figures: the six gaits' thigh angles and footfalls "
            "(Fig. 12, 15), the walk -> trot -> gallop transition with re-stabilisation "
            "time and pitch excursion (Fig. 13), the slope device in trot and gallop "
            "(Fig. 19), and Matsuoka-CPG vs GD-CPG vs RG-CPG for walk and gallop: pitch "
            "and roll ranges, yaw drift, speed and fitness (Fig. 20-24), each beside the "
            "paper's numbers, with a list of where the twin agrees and where it does not. "
            "The tables are printed too. --quick runs short episodes (CI)."
        ),
    )
    paper.add_argument("--quick", action="store_true",
                       help="short episodes: seconds instead of minutes, numbers indicative")
    paper.add_argument("--out", type=Path, default=Path("paper-report"), metavar="DIR",
                       help="directory for report.md and the figures (default ./paper-report)")
    paper.set_defaults(func=run)
    push = tasks.add_parser(
        "push",
        help="beyond the paper: RG-CPG on rough ground, pushed sideways harder and harder",
        description=(
            "Walk the quadruped with RG-CPG (Table IV gains) in each gait - walk, trot, "
            "gallop - over random rough ground (4 cm lowest to highest, +-2 cm) in the "
            "MuJoCo twin and, after a warm-up, push its trunk to the left: its velocity "
            "across its heading grows by dv at once, an impulse of the robot's mass (50 kg) "
            "times dv. Pushes of 0.1 to 1.2 m/s run side by side, with an unpushed row for "
            "the rough ground alone; a push is survived if the robot has not fallen "
            "(trunk tilted past 60 degrees or below 45% of its stand height) 4 s later. "
            "Prints a table: per gait the pushes survived and the largest push survived "
            "together with every smaller one. --quick tries 0.25, 0.5 and 1 m/s on short "
            "runs (CI)."
        ),
    )
    push.add_argument("--quick", action="store_true",
                      help="three pushes on short runs: seconds, numbers indicative")
    push.set_defaults(func=run_push)
    bench_heading.register(tasks)


def run(args: argparse.Namespace) -> int:
    try:
        report, tables = write_report(args.out, args.quick)
    except OSError as err:
        print(f"gaitd bench paper: cannot write to {args.out}: {err.strerror or err}",
              file=sys.stderr)
        return 1
    print(tables)
    print(f"\n{report}")
    return 0


def run_push(args: argparse.Namespace) -> int:
    trial = QUICK if args.quick else FULL
    print(push_table([push_gait(gait, trial) for gait in GAITS], trial))
    return 0
