"""No two classes of gaitd's five rooms share a name (issue 13).

Four classes were named ``Command`` and three ``Attitude``; a reader (and an import) had to
know which one was meant.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROOMS = ("controllers", "drivers", "sim_stub", "firmware_host", "calibration")


def test_every_class_name_is_defined_once() -> None:
    defined: dict[str, list[str]] = defaultdict(list)
    for room in ROOMS:
        for path in sorted((ROOT / room).rglob("*.py")):
            for node in ast.parse(path.read_text(encoding="utf-8")).body:
                if isinstance(node, ast.ClassDef):
                    defined[node.name].append(str(path.relative_to(ROOT)))
    twice = {name: where for name, where in defined.items() if len(where) > 1}
    assert not twice, f"class names defined more than once: {twice}"
