"""The channels of the live view and their JSON schemas (issue 14).

``/tick``, ``/status``, ``/log`` (``foxglove.Log``) and ``/tf``
(``foxglove.FrameTransform``) are the recording's own (:mod:`firmware_host.recording.schemas`),
so one Foxglove layout reads a live robot and an MCAP file alike. Only the live view has
``/joint_states`` (measured and commanded joint angles by name), ``/gait`` (the gait
diagram: one lane per leg, raised while the leg is in support) and ``/robot_description``
(the URDF as Foxglove's 3D panel takes it: the ``data`` of a ``std_msgs/String``).
"""

from __future__ import annotations

from firmware_host.recording.schemas import CHANNELS, Schema

_TIME = CHANNELS["/log"]["properties"]["timestamp"]
_NAMES: Schema = {"type": "array", "items": {"type": "string"}}

JOINT_STATES: Schema = {
    "title": "gaitd.JointStates",
    "description": "Joint angles by name: measured (0 for a joint in not_measured) and "
                   "commanded",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "tick": {"type": "integer", "minimum": 0},
        "name": _NAMES,
        "position": {"type": "array", "items": {"type": "number"},
                     "description": "rad, the last measured angle"},
        "not_measured": {**_NAMES, "description": "the joints that have not answered yet; "
                                                  "left out once all have"},
        "target": {"type": "array", "items": {"type": "number"},
                   "description": "rad, after the safety stage"},
    },
    "required": ["timestamp", "tick", "name", "position", "target"],
}

GAIT_DIAGRAM: Schema = {
    "title": "gaitd.GaitDiagram",
    "description": "Per leg: lane i is i + 0.8 while leg i supports the body, i in swing "
                   "(plot lane[0..L-1] to draw the gait diagram of §3.3)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "tick": {"type": "integer", "minimum": 0},
        "gait": {"type": "string"},
        "name": _NAMES,
        "support": {"type": "array", "items": {"type": "boolean"}},
        "phase": {"type": "array", "items": {"type": "number"}, "description": "rad"},
        "lane": {"type": "array", "items": {"type": "number"}},
    },
    "required": ["timestamp", "tick", "gait", "name", "support", "phase", "lane"],
}

ROBOT_DESCRIPTION: Schema = {
    "title": "std_msgs/String",
    "description": "The robot's URDF (gaitd urdf), for the 3D panel",
    "type": "object",
    "properties": {"data": {"type": "string"}},
    "required": ["data"],
}

LIVE_CHANNELS: dict[str, Schema] = {
    "/tick": CHANNELS["/tick"],
    "/status": CHANNELS["/status"],
    "/log": CHANNELS["/log"],
    "/tf": CHANNELS["/tf"],
    "/joint_states": JOINT_STATES,
    "/gait": GAIT_DIAGRAM,
    "/robot_description": ROBOT_DESCRIPTION,
}
"""Every topic ``gaitd foxglove`` advertises, with its schema (the name is its title)."""

SUPPORT_LANE = 0.8
