"""``pip install .`` is the robot's install: the service and its tools, no MuJoCo, no
matplotlib (issue 14, "A light install on the robot"); its ``gaitd run`` drives a
simulated robot as it would the real one.

A fresh virtual environment in a temporary folder gets a plain ``pip install`` of a copy
of the repository's tracked files (pip's ordinary index and wheel settings, as on any
machine), once for the module. It costs ~40 s on a loaded 2-core machine: slow.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from loopback import free_endpoint
from simrun import pointed_at_sim, tolerant_copy

from firmware_host.description.load import load_description, shipped_description_path
from firmware_host.simulation import SimulatedRobot

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]


def _tracked_copy(destination: Path) -> Path:
    """The files git tracks (and the working copy's version of each), not build leftovers
    or another install's egg-info."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                            check=True, timeout=60).stdout.decode().split("\0")
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    return destination


@pytest.fixture(scope="module")
def light(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``bin/`` of a venv with ``pip install .`` and nothing else."""
    root = tmp_path_factory.mktemp("light")
    source = _tracked_copy(root / "src")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    install = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", str(source)],
                             capture_output=True, text=True, timeout=600, check=False)
    assert install.returncode == 0, install.stdout + install.stderr
    return venv / "bin"


def _run(light: Path, *argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(light / argv[0]), *argv[1:]], capture_output=True, text=True,
                          timeout=timeout, check=False, cwd=light.parent)


def test_the_light_install_has_neither_mujoco_nor_matplotlib(light: Path) -> None:
    for module in ("mujoco", "matplotlib"):
        probe = _run(light, "python", "-c", f"import {module}")
        assert probe.returncode == 1 and "ModuleNotFoundError" in probe.stderr, module
    imported = _run(light, "python", "-c",
                    "import firmware_host.service, firmware_host.verbs.run, drivers, calibration")
    assert imported.returncode == 0, imported.stderr


def test_the_service_and_its_tools_work_from_the_light_install(
    light: Path, tmp_path: Path
) -> None:
    assert _run(light, "gaitd", "run", "--help").returncode == 0
    checked = _run(light, "gaitd", "check-config", str(shipped_description_path("quadruped")))
    assert checked.returncode == 0 and checked.stdout.rstrip().endswith(": OK"), checked.stderr
    # The service on the simulated hexapod: gaitd run's loop, modes, safety and drivers.
    walked = _run(light, "gaitd", "sim", "--config", str(tolerant_copy("hexapod", tmp_path)),
                  "--duration", "1", "--no-network")
    assert walked.returncode == 0, walked.stderr
    assert "final mode unloaded  faults: none" in walked.stdout + walked.stderr


def test_gaitd_run_from_the_light_install_walks_a_robot_and_walks_it_down(
    light: Path, tmp_path: Path
) -> None:
    """The robot's program, installed as on the robot, on a description whose ports are a
    simulated hexapod's; the light install's `gaitd cmd` walks it, SIGTERM walks it down."""
    config = tolerant_copy("hexapod", tmp_path)
    endpoint = free_endpoint()
    with SimulatedRobot(load_description(config)) as robot:
        config.write_text(pointed_at_sim(config.read_text(), robot.endpoints))
        service = subprocess.Popen(
            [str(light / "gaitd"), "run", "--config", str(config), "--no-record",
             "--listen", endpoint],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=light.parent,
        )
        try:
            assert service.stderr is not None
            lines: list[str] = []
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (lines and (
                    "mode standup -> stand" in lines[-1] or not lines[-1])):
                lines.append(service.stderr.readline())
            assert "mode standup -> stand" in lines[-1], "".join(lines)
            walk = _run(light, "gaitd", "cmd", "walk", "--connect", endpoint, "--timeout", "10",
                        timeout=60)
            assert walk.returncode == 0 and "mode walk" in walk.stdout, walk.stderr
            time.sleep(1.0)
            service.send_signal(signal.SIGTERM)
            out, err = service.communicate(timeout=40)
        finally:
            if service.poll() is None:
                service.kill()
                service.communicate()
    err = "".join(lines) + err
    assert service.returncode == 0, err
    assert "mode walk -> stopping" in err and "mode rest -> unloaded" in err
    assert "final mode unloaded  faults: none" in out, out


@pytest.mark.parametrize(("argv", "extras"), [
    (["sim", "--physics"], "gaitd sim --physics needs mujoco, which is not installed: "
                           "pip install 'gaitd[sim]'"),
    (["plot", "run.mcap"], "gaitd plot needs matplotlib, which is not installed: "
                           "pip install 'gaitd[plot]'"),
    (["tune", "--robot", "hexapod", "--gait", "tripod"],
     "gaitd tune needs mujoco and matplotlib, which are not installed: "
     "pip install 'gaitd[sim,plot]'"),
])
def test_a_verb_that_needs_an_extra_names_it(light: Path, argv: list[str], extras: str) -> None:
    refused = _run(light, "gaitd", *argv)
    assert refused.returncode == 2
    assert refused.stderr.strip().endswith(extras) and "Traceback" not in refused.stderr
