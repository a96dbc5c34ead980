"""The tree keeps its shape: layering, lint and types are tests, not advice."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _run(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, check=False)


def _tool(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is not installed; install the test extra: pip install -e '.[test]'")
    return path


def test_imports_point_down_the_rooms_table() -> None:
    result = _run(_tool("lint-imports"), "--no-cache")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_is_clean() -> None:
    result = _run(_tool("ruff"), "check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_clean() -> None:
    result = _run(sys.executable, "-m", "mypy")
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_document_the_code_and_readme_cite_is_in_the_repo() -> None:
    """A citation such as ``docs/design.md §2`` or ``docs/twin.md`` names a file that is
    here, and a cited section of this repo's design page exists."""
    cited = re.compile(r"(?<![\w./-])((?:docs|systemd)/[\w./-]+\.(?:md|toml|service|rules))"
                       r"(?: §(\d+))?")
    design = (ROOT / "docs/design.md").read_text(encoding="utf-8")
    sections = set(re.findall(r"^## (\d+)\.", design, flags=re.MULTILINE))
    missing = []
    sources = [ROOT / "README.md", *(
        p for room in ("controllers", "drivers", "sim_stub", "calibration", "firmware_host",
                       "systemd", "benchmarks", "tests")
        for p in (ROOT / room).rglob("*") if p.suffix in {".py", ".md", ".toml", ".service"}
    )]
    for source in sources:
        for match in cited.finditer(source.read_text(encoding="utf-8")):
            path, section = match.group(1).rstrip("."), match.group(2)
            if not (ROOT / path).is_file():
                missing.append(f"{source.relative_to(ROOT)}: {path}")
            elif path == "docs/design.md" and section and section not in sections:
                missing.append(f"{source.relative_to(ROOT)}: {path} §{section}")
    assert not missing, "\n".join(missing)
