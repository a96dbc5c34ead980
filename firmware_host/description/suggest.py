"""Error-message helpers: "did you mean" for a misspelt name, and values written as TOML.

A robot builder edits TOML, so an error shows a value as the file would hold it
(``{ kp = 1.5 }``, ``true``, ``"tripod"``), not as Python prints it.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def did_you_mean(word: str, choices: Iterable[str], show: Callable[[str], str] = repr) -> str:
    """``"; did you mean 'tripod'?"`` for the closest of ``choices``, written by ``show``
    (:func:`toml_value` for a value in a file, ``str`` for a key), or ``""`` if none is
    close (difflib's ratio ≥ 0.6, its default cut-off)."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean {show(close[0])}?" if close else ""


def unknown_choice(kind: str, word: str, choices: Iterable[str]) -> str:
    """``"unknown gait 'tripd'; known gaits: tripod, wave; did you mean 'tripod'?"``."""
    allowed = list(choices)
    return f"unknown {kind} {word!r}; known {kind}s: {', '.join(allowed)}" + did_you_mean(
        word, allowed
    )


def toml_value(value: Any) -> str:
    """``value`` written as TOML writes it (inline tables for mappings)."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {toml_value(v)}" for k, v in value.items())
        text = "{ " + items + " }" if items else "{}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(toml_value(v) for v in value) + "]"
    else:
        text = repr(value) if isinstance(value, float) else str(value)
    return text


def _key(name: object) -> str:
    text = str(name)
    bare = text and all(c.isalnum() or c in "-_" for c in text)
    return text if bare else toml_value(text)
