"""JSON schemas of the MCAP channels (docs/design.md §6), as Foxglove reads them.

Schema encoding ``jsonschema``, message encoding ``json``. The two well-known types carry
Foxglove's exact names (``foxglove.Log``, ``foxglove.FrameTransform``) and the fields
Foxglove's own schemas require (foxglove-sdk ``schemas/jsonschema``); a name that differs
by one character makes Foxglove treat the channel as an unknown type. gaitd's own
types are ``gaitd.Tick``, ``gaitd.Command`` and ``gaitd.Status``.

Foxglove's JSON-schema reader (``parseJsonSchema`` of its open-source ``mcap-support``, as
Lichtblick 1.28 still has it) takes exactly one ``type`` per field and drops the whole
channel for a field typed ``["number", "null"]``. So no value is ever null: the attitude
is left out while there is none, and a joint that has not answered yet reads 0 and is
named in ``not_measured``.
"""

from __future__ import annotations

import json
from typing import Any

Schema = dict[str, Any]

_TIME: Schema = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
    "required": ["sec", "nsec"],
}


def _numbers(description: str) -> Schema:
    return {"type": "array", "items": {"type": "number"}, "description": description}


_NAMES: Schema = {"type": "array", "items": {"type": "string"}}

LOG: Schema = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {
            "title": "foxglove.LogLevel",
            "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal",
            "type": "integer",
            "enum": [0, 1, 2, 3, 4, 5],
        },
        "message": {"type": "string"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}

_VECTOR3: Schema = {
    "title": "foxglove.Vector3",
    "type": "object",
    "properties": {axis: {"type": "number"} for axis in "xyz"},
    "required": list("xyz"),
}

_QUATERNION: Schema = {
    "title": "foxglove.Quaternion",
    "type": "object",
    "properties": {axis: {"type": "number"} for axis in "xyzw"},
    "required": list("xyzw"),
}

FRAME_TRANSFORM: Schema = {
    "title": "foxglove.FrameTransform",
    "description": "base_link in world: the simulated world's true pose in gaitd sim; "
                   "on a robot (no pose source) the IMU attitude and zero translation",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VECTOR3,
        "rotation": _QUATERNION,
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}

TICK: Schema = {
    "title": "gaitd.Tick",
    "description": "One control tick: timing, joint targets, CPG state, attitude, command",
    "type": "object",
    "properties": {
        "tick": {"type": "integer", "minimum": 0},
        "t": {"type": "number", "description": "s since the recording started"},
        "dt": {"type": "number", "description": "s handed to the controller"},
        "lateness_us": {"type": "number", "description": "µs from deadline to wake-up"},
        "mode": {"type": "string"},
        "gait": {"type": "string"},
        "joints": {
            "type": "object",
            "properties": {
                "name": _NAMES,
                "target": _numbers("rad"),
                "measured": _numbers("rad, the last measured angles; 0 for a joint in "
                                     "not_measured"),
                "not_measured": {**_NAMES, "description": "the joints that have not answered "
                                                          "yet; left out once all have"},
            },
            "required": ["name", "target", "measured"],
        },
        "legs": {
            "type": "object",
            "properties": {
                "name": _NAMES,
                "phase": _numbers("rad"),
                "amplitude": _numbers("CPG units"),
                "offset": _numbers("CPG units"),
                "feed": _numbers("rad, vestibular feedback (Eq. 11-13)"),
                "support": {"type": "array", "items": {"type": "boolean"}},
                "duty": {"type": "number", "description": "duty factor β in force (Eq. 4)"},
            },
            "required": ["name", "phase", "amplitude", "offset", "feed", "support", "duty"],
        },
        "attitude": {
            "type": "object",
            "properties": {
                **{axis: {"type": "number", "description": "rad; left out without an attitude"}
                   for axis in ("roll", "pitch", "yaw")},
                "stale": {"type": "boolean"},
            },
            "required": ["stale"],
        },
        "command": {"type": "object", "description": "the command state in force"},
    },
    "required": ["tick", "t", "dt", "lateness_us", "mode", "gait", "joints", "legs",
                 "attitude", "command"],
}

COMMAND: Schema = {
    "title": "gaitd.Command",
    "description": "An operator command and the reply it got",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "s since the recording started"},
        "verb": {"type": "string"},
        "args": {"type": "object"},
        "reply": {
            "type": "object",
            "properties": {"ok": {"type": "boolean"}},
            "required": ["ok"],
        },
    },
    "required": ["t", "verb", "args", "reply"],
}

STATUS: Schema = {
    "title": "gaitd.Status",
    "description": "The service's status as published on Zenoh",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "s since the recording started"},
        "status": {"type": "object"},
    },
    "required": ["t", "status"],
}

CHANNELS: dict[str, Schema] = {
    "/tick": TICK,
    "/command": COMMAND,
    "/status": STATUS,
    "/log": LOG,
    "/tf": FRAME_TRANSFORM,
}
"""Every channel gaitd records, with its schema; the schema name is its ``title``."""


def schema_bytes(schema: Schema) -> bytes:
    """The schema as stored in an MCAP Schema record."""
    return json.dumps(schema, sort_keys=True).encode()
