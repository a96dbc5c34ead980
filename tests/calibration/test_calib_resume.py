"""Checkpoints: a tune interrupted after any generation and resumed ends exactly as one
that never stopped; a checkpoint of another run, or none, is refused."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from calibration.de import Generation
from calibration.tuning import checkpoints, tune
from firmware_host.cli import main
from firmware_host.extras import MissingExtraError

RUN = {"generations": 4, "population": 5, "episode": 0.6, "seed": 3}


class StopTuneError(Exception):
    pass


def _interrupt_after(index: int) -> Callable[[Generation], None]:
    def on_generation(g: Generation) -> None:
        if g.index == index:
            raise StopTuneError

    return on_generation


def test_an_interrupted_tune_resumes_exactly_where_it_stopped(tmp_path: Path) -> None:
    whole = tune("hexapod", "tripod", **RUN)
    with pytest.raises(StopTuneError):
        tune("hexapod", "tripod", checkpoint=tmp_path, on_generation=_interrupt_after(2),
             **RUN)
    assert [p.name for p in checkpoints(tmp_path)] == [
        "generation-0000.json", "generation-0001.json", "generation-0002.json"]
    seen: list[int] = []
    resumed = tune("hexapod", "tripod", checkpoint=tmp_path, resume=True,
                   on_generation=lambda g: seen.append(g.index), **RUN)
    assert seen == [3, 4]  # generations 0-2 are not run again
    assert resumed.history == whole.history
    assert (resumed.kp, resumed.kr, resumed.ky) == (whole.kp, whole.kr, whole.ky)
    assert (resumed.de.population == whole.de.population).all()
    assert len(checkpoints(tmp_path)) == 5


def test_a_finished_run_resumed_with_more_generations_goes_on(tmp_path: Path) -> None:
    longer = tune("hexapod", "tripod", **{**RUN, "generations": 5})
    tune("hexapod", "tripod", checkpoint=tmp_path, **RUN)
    more = tune("hexapod", "tripod", checkpoint=tmp_path, resume=True,
                **{**RUN, "generations": 5})
    assert more.history == longer.history


@pytest.mark.parametrize(("change", "message"), [
    ({"seed": 4}, "its seed differ(s)"),
    ({"population": 6}, "its population differ(s)"),
    ({"episode": 0.5}, "its episode differ(s)"),
])
def test_a_checkpoint_of_another_run_is_refused(tmp_path: Path, change: dict[str, float],
                                                message: str) -> None:
    tune("hexapod", "tripod", checkpoint=tmp_path, **{**RUN, "generations": 0})
    before = {p: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        tune("hexapod", "tripod", checkpoint=tmp_path, resume=True, **{**RUN, **change})
    assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_resume_needs_a_checkpoint_and_a_fresh_run_an_empty_directory(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="holds no generation"):
        tune("hexapod", "tripod", checkpoint=tmp_path, resume=True, **RUN)
    with pytest.raises(ValueError, match="needs the checkpoint directory"):
        tune("hexapod", "tripod", resume=True, **RUN)
    tune("hexapod", "tripod", checkpoint=tmp_path, **{**RUN, "generations": 0})
    with pytest.raises(ValueError, match="already holds a tune's checkpoints"):
        tune("hexapod", "tripod", checkpoint=tmp_path, **RUN)
    (tmp_path / "generation-0001.json").write_text("{not json")
    with pytest.raises(ValueError, match="is not a tune checkpoint"):
        tune("hexapod", "tripod", checkpoint=tmp_path, resume=True, **RUN)


CLI = ["tune", "--robot", "hexapod", "--gait", "tripod", "--generations", "10",
       "--population", "5", "--episode", "0.6", "--seed", "3"]


@pytest.mark.slow  # two 11-generation tunes and a process start: 10-15 s when loaded
def test_gaitd_tune_killed_mid_run_resumes_to_the_uninterrupted_result(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    whole.mkdir()
    cut.mkdir()
    assert main([*CLI, "--checkpoint", str(whole), "--out", str(whole / "t.toml")]) == 0
    # The same tune in a process of its own, SIGKILLed once generation 1 is saved.
    child = subprocess.Popen([sys.executable, "-m", "firmware_host.cli", *CLI,
                              "--checkpoint", str(cut),
                              "--out", str(cut / "t.toml")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (cut / "generation-0001.json").exists() and child.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        child.kill()
    finally:
        child.wait(timeout=30)
    saved = len(checkpoints(cut))
    assert 2 <= saved < 11 and not (cut / "t.toml").exists()  # it died mid-run
    capsys.readouterr()
    assert main([*CLI, "--checkpoint", str(cut), "--resume", "--out", str(cut / "t.toml")]) == 0
    assert f" {saved}/10 " in capsys.readouterr().err  # it went on from the last saved one
    assert (cut / "generation-0010.json").read_bytes() == \
        (whole / "generation-0010.json").read_bytes()
    assert (cut / "t.toml").read_text() == (whole / "t.toml").read_text()
    assert (cut / "t.history.csv").read_text() == (whole / "t.history.csv").read_text()


@pytest.mark.parametrize(("argv", "message"), [
    (["--resume"], "--resume needs --checkpoint DIR"),
    (["--checkpoint", "{tmp}/nowhere"], "is not a directory"),
    (["--checkpoint", "{tmp}", "--resume"], "holds no checkpoint"),
    (["--workers", "2"], "--address, --workers and --chunk are for --executor ray"),
    (["--address", "auto"], "--address, --workers and --chunk are for --executor ray"),
    (["--chunk", "3"], "--address, --workers and --chunk are for --executor ray"),
    (["--executor", "ray", "--workers", "0"], "--workers must be ≥ 1, got 0"),
    (["--executor", "ray", "--chunk", "0"], "--chunk must be ≥ 1, got 0"),
])
def test_gaitd_tune_refuses_bad_checkpoint_and_executor_options(
        argv: list[str], message: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main([*CLI, "--out", str(tmp_path / "x.toml"), *argv]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_gaitd_tune_refuses_to_overwrite_or_to_resume_another_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    first = [*CLI, "--generations", "0", "--checkpoint", str(tmp_path),
             "--out", str(tmp_path / "x.toml")]
    assert main(first) == 0
    before = {p: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert main(first) == 2
    assert "already holds a tune; pass --resume" in capsys.readouterr().err
    assert main([*first, "--resume", "--seed", "4"]) == 2
    assert "checkpoint of another tune: its seed differ(s)" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_without_ray_the_error_names_the_cluster_extra() -> None:
    message = str(MissingExtraError("ray", "gaitd tune --executor ray"))
    assert message == ("gaitd tune --executor ray needs ray, which is not installed: "
                       "pip install 'gaitd[cluster]'")
