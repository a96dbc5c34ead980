"""JSON with ``null`` for every non-finite number: the one place NaN becomes null.

Zenoh payloads, MCAP messages and replayed telemetry are all JSON (docs/design.md §6), and
strict readers (Foxglove, browsers) refuse the ``NaN`` token Python would write. A NaN in
gaitd means "not measured" (a joint that has not answered yet), so it is written as
``null``; so is ±inf, which JSON cannot spell either.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def nullable(values: Iterable[float]) -> list[float | None]:
    """``values`` as a list of floats, ``None`` where a value is not finite (the per-tick
    fast path: one pass, no exception)."""
    return [v if math.isfinite(v) else None for v in map(float, values)]


def finite(value: Any) -> Any:
    """``value`` with every non-finite float inside replaced by ``None``; containers (and
    anything with ``tolist``: numpy arrays and scalars) are rebuilt, the rest returned as is."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    tolist = getattr(value, "tolist", None)
    return finite(tolist()) if tolist is not None else value


def dumps(obj: Any, default: Callable[[Any], Any]) -> str:
    """Compact strict JSON of ``obj``; ``default`` turns other types into JSON ones, and a
    non-finite number anywhere is written as ``null``."""
    try:
        return _strict(default).encode(obj)
    except ValueError:  # a NaN somewhere: rare (a bad command, a NaN measurement)
        plain = json.loads(json.dumps(obj, default=default))
        return json.dumps(finite(plain), separators=(",", ":"), allow_nan=False)


@functools.cache
def _strict(default: Callable[[Any], Any]) -> json.JSONEncoder:
    """The encoder :func:`dumps` uses with ``default``, built once: ``json.dumps`` with
    options builds a new one per call, a tenth of a small payload's time."""
    return json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=default)
