"""Every channel gaitd records or serves parses in Foxglove's JSON-schema reader.

Foxglove (and Lichtblick, its open-source fork) turn a channel's JSON schema into message
definitions with ``parseJsonSchema`` (``packages/mcap-support/src/parseJsonSchema.ts``),
and drop the whole channel when one field is not of a shape it knows: the attitude and
lateness plots of a layout then stay empty. :func:`foxglove_fields` applies that
reader's rules, so a schema it refuses fails here instead of in the viewer.
"""

from __future__ import annotations

from typing import Any

import pytest

from firmware_host.liveview.schemas import LIVE_CHANNELS
from firmware_host.recording.schemas import CHANNELS

_SCALARS = {"boolean", "string", "number", "integer"}


class RefusedError(Exception):
    """What parseJsonSchema throws."""


def foxglove_fields(schema: dict[str, Any], path: str = "") -> list[str]:
    """The message paths parseJsonSchema makes of an object ``schema``; RefusedError where
    it throws: a ``type`` that is not one string of object, array, boolean, string, number,
    integer; a string with a contentEncoding other than base64 (none for array items); an
    array whose items are not one of those; a ``oneOf`` that is not all numeric consts."""
    if schema.get("type") != "object":
        raise RefusedError(f"{path or 'root'}: expected type object, got {schema.get('type')!r}")
    fields = []
    for name, field in (schema.get("properties") or {}).items():
        where = f"{path}.{name}" if path else name
        if "oneOf" in field:
            if not all(isinstance(alt.get("const"), int | float) for alt in field["oneOf"]):
                raise RefusedError(f"{where}: oneOf alternatives must have number values")
            fields.append(where)
        elif field.get("type") == "array":
            fields += _array_fields(field.get("items") or {}, f"{where}[]")
        else:
            fields += _fields(field, where)
    return fields


def _fields(field: dict[str, Any], where: str) -> list[str]:
    kind = field.get("type")
    if kind == "object":
        return foxglove_fields(field, where)
    if not isinstance(kind, str) or kind not in _SCALARS:
        raise RefusedError(f"{where}: unsupported type {kind!r}")
    if kind == "string" and field.get("contentEncoding", "base64") != "base64":
        raise RefusedError(f"{where}: unsupported contentEncoding")
    return [where]


def _array_fields(items: dict[str, Any], where: str) -> list[str]:
    item = items.get("type")
    if item == "object":
        return foxglove_fields(items, where)
    if not isinstance(item, str) or item not in _SCALARS or (
            item == "string" and "contentEncoding" in items):
        raise RefusedError(f"{where}: unsupported type {item!r} for array item")
    return [where]


@pytest.mark.parametrize("topic", sorted(set(CHANNELS) | set(LIVE_CHANNELS)))
def test_foxglove_reads_every_channel_schema(topic: str) -> None:
    schema = LIVE_CHANNELS.get(topic) or CHANNELS[topic]
    fields = foxglove_fields(schema)
    assert fields, topic


def test_the_plotted_paths_are_message_fields() -> None:
    """The layout's plots (attitude, loop lateness) read these fields of /tick."""
    fields = foxglove_fields(CHANNELS["/tick"])
    for path in ("lateness_us", "attitude.roll", "attitude.pitch", "attitude.yaw",
                 "joints.measured[]", "joints.target[]"):
        assert path in fields, path


def test_the_reader_refuses_what_foxglove_refuses() -> None:
    nullable = {"type": "object", "properties": {"pitch": {"type": ["number", "null"]}}}
    with pytest.raises(RefusedError, match="pitch: unsupported type"):
        foxglove_fields(nullable)
    items = {"type": "object",
             "properties": {"q": {"type": "array", "items": {"type": ["number", "null"]}}}}
    with pytest.raises(RefusedError, match=r"q\[\]: unsupported type"):
        foxglove_fields(items)
