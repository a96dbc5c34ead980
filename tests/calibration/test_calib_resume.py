"""Checkpoints: a tune interrupted after any generation and resumed ends exactly as one
that never stopped; a checkpoint of another run, or none, is refused."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from calibration.de import Generation
from calibration.tuning import checkpoints, tune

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
