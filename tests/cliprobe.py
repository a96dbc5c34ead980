"""Run ``gaitd`` in a fresh interpreter and see which optional packages it imported."""

from __future__ import annotations

import json
import subprocess
import sys


def modules_after(
    argv: list[str],
    blocked: tuple[str, ...] = (),
    watched: tuple[str, ...] = ("mujoco", "matplotlib"),
) -> tuple[int, str, list[str]]:
    """``gaitd ARGV`` in a fresh interpreter with ``blocked`` packages made unimportable (as
    if not installed); its exit code, stderr, and which of ``watched`` it imported."""
    code = (
        "import sys\n"
        f"for name in {blocked!r}: sys.modules[name] = None\n"
        "from firmware_host.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as done:\n"
        "    rc = done.code\n"
        "import json\n"
        f"print(rc, json.dumps([m for m in {watched!r} if sys.modules.get(m)]))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    rc, imported = result.stdout.strip().splitlines()[-1].split(" ", 1)
    return int(rc), result.stderr, json.loads(imported)
