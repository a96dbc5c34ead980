"""``gaitd tune``: DE-tune a gait's feedback gains in the twin; write them into a copy of
the robot description (§4.2, §5.2, Fig. 16)."""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import TextIO

from calibration.cluster import CHUNK, ray_executor
from calibration.de import GENERATIONS_PAPER, POPULATION_PAPER, Generation
from calibration.episode import DescribedRobot
from calibration.scenarios import (
    Scenario,
    ScenarioError,
    check_episode,
    load_scenarios,
    shipped_scenarios_path,
)
from calibration.sensing import IMU_RATE_HZ, ImuTiming
from calibration.tuning import (
    BOUNDS,
    EPISODE_S,
    CheckpointError,
    EpisodeSpec,
    Executor,
    ExecutorFactory,
    FloatArray,
    LocalExecutor,
    TuneResult,
    checkpoints,
    history_csv,
    plot_history,
    tune,
)
from firmware_host.app import build_locomotion, gaits_of, layout_of
from firmware_host.description.body import pd_joint
from firmware_host.description.load import (
    SHIPPED_ROBOTS,
    load_description,
    parse_description,
    shipped_description_path,
)
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError
from firmware_host.description.suggest import did_you_mean
from firmware_host.extras import MissingExtraError, require

_BAR = 28


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    low, high = BOUNDS[0]
    parser = subparsers.add_parser(
        "tune",
        help="tune a gait's feedback gains k_p, k_r, k_y by differential evolution in the twin",
        description=(
            "Differential evolution as the paper's §4.2 (Eq. 14-17; F = 3.0, CR = 0.9) over "
            f"the vestibular feedback gains k_p, k_r, k_y in [{low:g}, {high:g}], each "
            "generation one batched run of the whole population in the MuJoCo twin on flat "
            "ground (or --terrain slope), scored by the fitness of Eq. 18-21 (mean speed x "
            "attitude factors; a fall scores -inf). Writes the description (--robot's, or "
            "--config FILE) with the best gains as [feedback.GAIT] to --out, the "
            "per-generation history beside it "
            "(.history.csv) and its plot (.history.png, the paper's Fig. 16). With --scenarios "
            "every individual runs every scenario of a file (robust tuning); --executor ray "
            "runs the episodes on Ray; --checkpoint/--resume survive an interruption. The "
            "same seed gives the same result on any executor. Progress (generations, "
            "episodes/s, workers, best fitness) goes to stderr. Exit 0 on success, 2 on bad "
            "arguments."
        ),
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--robot", choices=SHIPPED_ROBOTS, help="shipped robot")
    source.add_argument("--config", type=Path, metavar="FILE",
                        help="any robot description (TOML): its layout, rate, body and "
                             "actuators make the twin, and the copy written is of this file")
    parser.add_argument("--gait", required=True, help="gait preset whose gains to tune")
    parser.add_argument("--generations", type=int, default=GENERATIONS_PAPER, metavar="G",
                        help=f"DE generations (default {GENERATIONS_PAPER}, Table III)")
    parser.add_argument("--population", type=int, default=POPULATION_PAPER, metavar="N",
                        help=f"DE population (default {POPULATION_PAPER}, Table III)")
    parser.add_argument("--episode", type=float, default=EPISODE_S, metavar="S",
                        help=f"seconds per evaluation episode (default {EPISODE_S:g})")
    parser.add_argument("--seed", type=int, default=0, help="seed of DE and episodes (default 0)")
    parser.add_argument("--terrain", choices=("flat", "slope"), default="flat",
                        help="ground of the episodes: flat, or the slope device of §5.3 "
                             "(default flat)")
    parser.add_argument("--scenarios", metavar="FILE",
                        help="robust tuning: every individual runs every scenario of this "
                             "TOML file (terrain, slope, push, seed, payload, weight) and "
                             "scores their weighted mean, a fall in any a fall; 'robust' is "
                             "the set shipped for the robot (replaces --terrain)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="where the episodes run: this process (default), or Ray tasks "
                             "on actors (pip install 'gaitd[cluster]')")
    parser.add_argument("--address", metavar="ADDR",
                        help="Ray cluster to use: auto, or ray://HOST:10001 (default: start a "
                             "Ray on this machine, loopback only, no dashboard)")
    parser.add_argument("--workers", type=int, metavar="W",
                        help="Ray actors (default: one per CPU of the cluster)")
    parser.add_argument("--chunk", type=int, metavar="K",
                        help=f"individuals per Ray task (default {CHUNK}): larger batches "
                             "cost less per episode, smaller ones spread over more workers; "
                             "the result is the same")
    parser.add_argument("--checkpoint", type=Path, metavar="DIR",
                        help="save the DE state after every generation in DIR (an existing "
                             "directory without a checkpoint, unless --resume)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the tune checkpointed in --checkpoint DIR exactly "
                             "where it stopped (same arguments; --generations may be larger)")
    parser.add_argument("--out", type=Path, metavar="FILE",
                        help="description to write (default ./ROBOT-GAIT-tuned.toml)")
    parser.set_defaults(func=run)


def with_feedback(text: str, gait: str, kp: float, kr: float, ky: float) -> str:
    """``text`` (a TOML description) with ``[feedback.<gait>]`` set to the gains, replacing
    a table of that name if there is one, comments and everything else kept."""
    header = re.compile(rf"^\s*\[\s*feedback\s*\.\s*(\"{re.escape(gait)}\"|{re.escape(gait)})"
                        rf"\s*\]\s*(#.*)?$")
    lines, out, skipping = text.splitlines(), [], False
    for line in lines:
        if header.match(line):
            skipping = True
            continue
        if skipping and re.match(r"^\s*\[", line):
            skipping = False
        if not skipping:
            out.append(line)
    while out and not out[-1].strip():
        out.pop()
    out += ["", "# tuned by gaitd tune (DE, Eq. 14-17; fitness Eq. 18-21)",
            f"[feedback.{gait}]", f"kp = {kp:.4f}", f"kr = {kr:.4f}", f"ky = {ky:.4f}", ""]
    return "\n".join(out)


class Progress:
    """A one-line progress bar on ``stream`` (a line per generation if not a terminal)."""

    def __init__(self, label: str, generations: int, stream: TextIO, *,
                 episodes_per_generation: int) -> None:
        self._label, self._total, self._stream = label, generations, stream
        self._per_generation = episodes_per_generation
        self.executor: Executor | None = None  # for its worker count, once it has started
        self._start = time.perf_counter()
        self._tty = stream.isatty()
        self._done = 0  # generations run by this process (a resumed run skips some)

    def restart(self) -> None:
        """Time from now on (the executor has started: a Ray start is not episodes)."""
        self._start = time.perf_counter()

    def __call__(self, g: Generation) -> None:
        self._done += 1
        workers = self.executor.workers if self.executor is not None else 1
        done = g.index / self._total if self._total else 1.0
        elapsed = time.perf_counter() - self._start
        left = self._total - g.index
        eta = elapsed / self._done * left if left else math.nan
        rate = self._done * self._per_generation / elapsed if elapsed > 0 else math.nan
        bar = "#" * round(done * _BAR)
        line = (f"{self._label} [{bar:<{_BAR}}] {g.index}/{self._total}  best {g.best:.4f}  "
                f"mean {g.mean:.4f}  fell {g.failed}  {rate:.1f} episodes/s on "
                f"{workers} worker{'s' if workers != 1 else ''}  {elapsed:5.0f} s"
                + (f"  eta {eta:4.0f} s" if math.isfinite(eta) else ""))
        if self._tty:
            end = "\n" if g.index == self._total else ""
            self._stream.write(f"\r{line}{end}")
        else:
            self._stream.write(line + "\n")
        self._stream.flush()


class _Timed:
    """``executor``, restarting ``progress``'s clock once it has started."""

    def __init__(self, executor: Executor, progress: Progress) -> None:
        self._executor, self._progress = executor, progress

    @property
    def workers(self) -> int:
        return self._executor.workers

    def evaluate(self, x: FloatArray) -> FloatArray:
        return self._executor.evaluate(x)

    def __enter__(self) -> Executor:
        self._executor.__enter__()
        self._progress.restart()
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._executor.__exit__(kind, err, tb)


def described_robot(d: RobotDescription) -> DescribedRobot:
    """The episodes' view of ``d``, built as the service and ``gaitd sim --physics`` build
    theirs (its gaits with its [feedback] gains, its rate, the twin's body and drives)."""
    layout = layout_of(d)
    index = {j.name: i for i, j in enumerate(d.joints)}
    actuator = d.servo if d.servo is not None else {
        index[j.name]: pd_joint(j) for j in d.joints if j.role != "hip"}
    imu = None if d.imu is None else ImuTiming.of(d.imu.protocol, d.imu.baud, IMU_RATE_HZ)
    return DescribedRobot(d.kind, layout, gaits_of(d), d.rate_hz, d.body, actuator, imu)


def _description(args: argparse.Namespace) -> RobotDescription:
    return load_description(args.config or shipped_description_path(args.robot))


def _check(args: argparse.Namespace, description: RobotDescription) -> str | None:
    gaits = gaits_of(description)
    if args.gait not in gaits:
        return (f"unknown gait {args.gait!r} for the {args.robot or description.robot_id}; "
                f"known: {', '.join(gaits)}" + did_you_mean(args.gait, gaits))
    if args.generations < 0:
        return f"--generations must be ≥ 0, got {args.generations}"
    if args.population < 4:
        return f"--population must be ≥ 4 (Eq. 15 draws three others), got {args.population}"
    if not (math.isfinite(args.episode) and args.episode > 0.0):
        return f"--episode must be a positive number of seconds, got {args.episode}"
    return _check_run(args)


def _check_run(args: argparse.Namespace) -> str | None:
    """The checkpoint and executor options' problem, None if they are fine."""
    if args.resume and args.checkpoint is None:
        return "--resume needs --checkpoint DIR (the directory of the tune to continue)"
    if args.checkpoint is not None:
        if not args.checkpoint.is_dir():
            return f"--checkpoint {args.checkpoint} is not a directory"
        has = bool(checkpoints(args.checkpoint))
        if args.resume and not has:
            return f"--resume: {args.checkpoint} holds no checkpoint (generation-*.json)"
        if not args.resume and has:
            return (f"--checkpoint {args.checkpoint} already holds a tune; pass --resume to "
                    f"continue it, or choose an empty directory")
    if args.executor != "ray" and (args.address, args.workers, args.chunk) != (None,) * 3:
        return "--address, --workers and --chunk are for --executor ray"
    bad = [f"--{name} must be ≥ 1, got {value}" for name, value in
           (("workers", args.workers), ("chunk", args.chunk)) if value is not None and value < 1]
    return bad[0] if bad else None


def _scenarios(args: argparse.Namespace, kind: str) -> tuple[Scenario, ...] | None:
    """The scenarios --scenarios names (ScenarioError if unusable), None without it."""
    if args.scenarios is None:
        return None
    path = shipped_scenarios_path(kind) if args.scenarios == "robust" else Path(args.scenarios)
    scenarios = load_scenarios(path)
    check_episode(scenarios, args.episode)
    return scenarios


def _executor(args: argparse.Namespace) -> ExecutorFactory:
    """The executor --executor names (MissingExtraError without Ray installed; the
    executor imports it when it starts)."""
    if args.executor == "local":
        return LocalExecutor
    require("ray", needed_for="gaitd tune --executor ray")
    return ray_executor(address=args.address, workers=args.workers, chunk=args.chunk or CHUNK)


def write_outputs(result: TuneResult, out: Path, source_text: str | None = None
                  ) -> tuple[Path, Path, Path]:
    """The tuned description (validated as ``check-config`` would), history CSV and plot;
    ``source_text`` the description tuned (default the shipped one of ``result.robot``)."""
    if source_text is None:
        source_text = shipped_description_path(result.robot).read_text(encoding="utf-8")
    text = with_feedback(source_text, result.gait, result.kp, result.kr, result.ky)
    description = parse_description(text, str(out))
    build_locomotion(description)
    written = dict(description.feedback)[result.gait]
    if not all(math.isclose(a, b, abs_tol=1e-4) for a, b in
               zip((result.kp, result.kr, result.ky), (written.kp, written.kr, written.ky),
                   strict=True)):
        raise ConfigError(str(out), f"feedback.{result.gait}",
                          "the gains did not land in the copy (an inline feedback table?)")
    out.write_text(text, encoding="utf-8")
    csv, png = out.with_suffix(".history.csv"), out.with_suffix(".history.png")
    csv.write_text(history_csv(result.history), encoding="utf-8")
    plot_history(result.history, png, f"{result.robot} {result.gait}: DE fitness per "
                                      f"generation (N = {len(result.de.population)})")
    return out, csv, png


def run(args: argparse.Namespace) -> int:
    scenarios = None
    try:
        description = _description(args)
        problem = _check(args, description)
        if problem is None:
            scenarios = _scenarios(args, description.kind)
            executor = _executor(args)
    except (ConfigError, ScenarioError, MissingExtraError) as err:
        problem = str(err)
    if problem:
        print(f"gaitd tune: {problem}", file=sys.stderr)
        return 2
    name = args.robot or description.robot_id
    out: Path = args.out or Path(f"{name}-{args.gait}-tuned.toml")
    if not out.parent.is_dir():
        print(f"gaitd tune: no directory {out.parent} for --out", file=sys.stderr)
        return 2
    count = len(scenarios) if scenarios is not None else 1
    robot = args.robot or described_robot(description)
    progress = Progress(f"tune {name}/{args.gait}", args.generations, sys.stderr,
                        episodes_per_generation=args.population * count)

    def counted(spec: EpisodeSpec) -> Executor:
        progress.executor = executor(spec)
        return _Timed(progress.executor, progress)

    try:
        result = tune(robot, args.gait, generations=args.generations,
                      population=args.population, episode=args.episode, seed=args.seed,
                      terrain=args.terrain, scenarios=scenarios, executor=counted,
                      checkpoint=args.checkpoint, resume=args.resume,
                      on_generation=progress)
    except CheckpointError as err:
        print(f"gaitd tune: {err}", file=sys.stderr)
        return 2
    try:
        files = write_outputs(result, out, description.text)
    except (ConfigError, OSError) as err:
        print(f"gaitd tune: cannot write the tuned description: {err}", file=sys.stderr)
        return 1
    first = result.history[0]
    print(f"{name} {args.gait}: kp = {result.kp:.4f}, kr = {result.kr:.4f}, "
          f"ky = {result.ky:.4f}; fitness {result.fitness:.4f} (initial population best "
          f"{first.best:.4f}, mean {first.mean:.4f}); {result.de.evaluations} episodes of "
          f"{result.episode:g} s in {result.wall:.0f} s")
    for path in files:
        print(path)
    return 0
