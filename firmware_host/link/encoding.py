"""JSON encoding of everything the link sends (docs/design.md §6: JSON payloads).

Payloads are built by the control loop, so two conveniences live here rather than in every
caller: numpy arrays and scalars are written as lists and numbers, and a non-finite float
(a NaN measurement) is written as ``null`` (:mod:`firmware_host.jsonsafe`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import zenoh

from firmware_host.jsonsafe import dumps

JSON = zenoh.Encoding.APPLICATION_JSON


def encode_json(payload: Mapping[str, Any]) -> bytes:
    """Compact UTF-8 JSON of ``payload``; NaN and ±inf become ``null``."""
    return dumps(payload, default=_builtin).encode()


def decode_json(data: bytes) -> Any:
    """Parse what :func:`encode_json` wrote (and any other JSON)."""
    return json.loads(data)


def _builtin(value: object) -> object:
    tolist = getattr(value, "tolist", None)
    if tolist is None:
        raise TypeError(f"{type(value).__name__} is not JSON serialisable")
    return tolist()
