"""``pip install .`` is the robot's install: the service and its tools, no MuJoCo, no
matplotlib (issue 14, "A light install on the robot").

A fresh virtual environment in a temporary folder gets a plain ``pip install`` of a copy
of the repository's tracked files (pip's ordinary index and wheel settings, as on any
machine), once for the module. It costs ~40 s on a loaded 2-core machine: slow.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_host.description.load import shipped_description_path

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent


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


def test_the_service_and_its_tools_work_from_the_light_install(light: Path) -> None:
    assert _run(light, "gaitd", "run", "--help").returncode == 0
    checked = _run(light, "gaitd", "check-config", str(shipped_description_path("quadruped")))
    assert checked.returncode == 0 and checked.stdout.rstrip().endswith(": OK"), checked.stderr
    # The service on the simulated hexapod: gaitd run's loop, modes, safety and drivers.
    walked = _run(light, "gaitd", "sim", "--duration", "1", "--no-network")
    assert walked.returncode == 0, walked.stderr
    assert "final mode unloaded  faults: none" in walked.stdout + walked.stderr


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
