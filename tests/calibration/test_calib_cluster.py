"""The Ray executor (issue 15): the same seed gives bit-identical results with the local
executor and with Ray on 1 and on 2 workers; a worker killed mid-generation is restarted
and changes nothing; the local Ray listens on loopback only.

Ray runs in child processes (``gaitd tune --executor ray``, ``ray_kill_run.py``), so its
threads, sockets and processes never enter the test process; ``ray.shutdown`` in the
child stops them. Each start of Ray costs ~8 s on a loaded 2-core machine: slow."""

from __future__ import annotations

import ipaddress
import json
import subprocess
import sys
from pathlib import Path

import pytest

from calibration.tuning import tune
from firmware_host.cli import main

pytestmark = pytest.mark.slow

HERE = Path(__file__).resolve().parent
SCENARIOS = """
[[scenario]]
name = "flat"
weight = 2

[[scenario]]
name = "rough-pushed"
terrain = "rough"
seed = 4
push = 0.1
payload = 0.3
"""
# 7 individuals in units of 3: 3 + 3 + 1 per scenario on Ray.
TUNE = ["tune", "--robot", "hexapod", "--gait", "tripod", "--generations", "2",
        "--population", "7", "--episode", "0.5", "--seed", "11"]


def _gaitd(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "firmware_host.cli", *argv],
                          capture_output=True, text=True, timeout=240, check=False)


def test_local_and_ray_on_one_and_two_workers_give_bit_identical_tunes(tmp_path: Path) -> None:
    scenarios = tmp_path / "scenarios.toml"
    scenarios.write_text(SCENARIOS)
    runs = {}
    for name, extra in (("local", []),
                        ("ray-1", ["--executor", "ray", "--workers", "1", "--chunk", "3"]),
                        ("ray-2", ["--executor", "ray", "--workers", "2", "--chunk", "3"])):
        where = tmp_path / name
        where.mkdir()
        argv = [*TUNE, "--scenarios", str(scenarios), "--checkpoint", str(where),
                "--out", str(where / "t.toml"), *extra]
        if name == "local":
            assert main(argv) == 0
        else:
            done = _gaitd(*argv)
            assert done.returncode == 0, done.stderr
            workers = name[-1]
            assert f"on {workers} worker{'s' if workers == '2' else ''} " in done.stderr
        runs[name] = where
    for name in ("ray-1", "ray-2"):
        # The whole DE state, floats at full precision: population, fitness, generator,
        # history; and the written description and history.
        for file in ("generation-0000.json", "generation-0002.json", "t.toml",
                     "t.history.csv"):
            assert (runs[name] / file).read_bytes() == (runs["local"] / file).read_bytes(), \
                (name, file)


def test_a_worker_killed_mid_generation_is_retried_and_changes_nothing() -> None:
    killed = subprocess.Popen([sys.executable, str(HERE / "ray_kill_run.py")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:  # the local reference tune meanwhile: the Ray run mostly waits on its cluster
        local = tune("hexapod", "tripod", generations=3, population=10, episode=3.0, seed=5)
        out, err = killed.communicate(timeout=240)
    finally:
        if killed.poll() is None:
            killed.kill()
            killed.communicate()
    assert killed.returncode == 0, err
    report = json.loads(out.strip().splitlines()[-1])
    before, after = report["pids_before"], report["pids_after"]
    assert after[0] != before[0] and after[1] == before[1]  # the killed one was restarted
    assert report["generation_1_at"] < report["killed_at"] < report["generation_2_at"]
    assert [list(g.best_x) for g in local.history] == \
        [g["best_x"] for g in report["history"]]
    assert [(g.best, g.mean, g.worst, g.failed) for g in local.history] == \
        [(g["best"], g["mean"], g["worst"], g["failed"]) for g in report["history"]]
    # The local Ray it ran on listened on loopback only.
    assert report["sockets"]
    for socket in report["sockets"]:
        address = ipaddress.ip_address(socket.rsplit(":", 1)[0])
        mapped = getattr(address, "ipv4_mapped", None)
        assert address.is_loopback or (mapped is not None and mapped.is_loopback), socket
