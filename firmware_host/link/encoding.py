"""JSON encoding of everything the link sends (docs/design.md §6: JSON payloads).

Payloads are built by the control loop, so two conveniences live here rather than in every
caller: numpy arrays and scalars are written as lists and numbers, and a non-finite float
(a NaN measurement) is written as ``null``, because strict JSON readers (Foxglove, browsers)
refuse the ``NaN`` token Python would emit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import zenoh

JSON = zenoh.Encoding.APPLICATION_JSON


def encode_json(payload: Mapping[str, Any]) -> bytes:
    """Compact UTF-8 JSON of ``payload``; NaN and ±inf become ``null``."""
    try:
        text = json.dumps(payload, separators=(",", ":"), allow_nan=False, default=_builtin)
    except ValueError:
        text = json.dumps(_finite(payload), separators=(",", ":"), default=_builtin)
    return text.encode()


def decode_json(data: bytes) -> Any:
    """Parse what :func:`encode_json` wrote (and any other JSON)."""
    return json.loads(data)


def _builtin(value: object) -> object:
    tolist = getattr(value, "tolist", None)
    if tolist is None:
        raise TypeError(f"{type(value).__name__} is not JSON serialisable")
    return tolist()  # a NaN inside makes dumps raise, and encode_json retries with _finite


def _finite(value: object) -> object:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    tolist = getattr(value, "tolist", None)
    return _finite(tolist()) if tolist is not None else value
