"""The saved Foxglove layout (docs/foxglove/layout.json) shows only what ``gaitd foxglove``
serves: 3D view of the URDF following base_link, the gait diagram, attitude, loop
lateness and the log (issue 14)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from firmware_host.description.kinematics import BASE_LINK
from firmware_host.liveview.schemas import LIVE_CHANNELS

LAYOUT = Path(__file__).parents[2] / "docs" / "foxglove" / "layout.json"
_PATH = re.compile(r"^(/[A-Za-z_]+)((?:\.[A-Za-z_]+|\[\d+\])*)$")


def layout() -> dict[str, Any]:
    loaded: dict[str, Any] = json.loads(LAYOUT.read_text())
    return loaded


def panels_in(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return panels_in(node["first"]) + panels_in(node["second"])


def field_schema(path: str) -> dict[str, Any]:
    """The schema of the field a Foxglove message path names (``/tick.attitude.roll``,
    ``/gait.lane[3]``); fails on a topic or field the live view does not have."""
    found = _PATH.match(path)
    assert found is not None, f"not a message path: {path!r}"
    topic, rest = found.groups()
    assert topic in LIVE_CHANNELS, f"{path}: topic {topic} is not served"
    schema = LIVE_CHANNELS[topic]
    for step in re.findall(r"\.[A-Za-z_]+|\[\d+\]", rest):
        if step.startswith("["):
            assert schema["type"] == "array", f"{path}: {step} indexes a non-array"
            schema = schema["items"]
        else:
            assert step[1:] in schema.get("properties", {}), f"{path}: no field {step[1:]}"
            schema = schema["properties"][step[1:]]
    return schema


def test_the_layout_has_its_five_panels_and_a_tree_of_exactly_them() -> None:
    loaded = layout()
    panels = loaded["configById"]
    assert sorted(panels_in(loaded["layout"])) == sorted(panels)
    assert sorted(p.split("!")[0] for p in panels) == ["3D", "Plot", "Plot", "Plot", "RosOut"]
    titles = {p: c["foxglovePanelTitle"] for p, c in panels.items()}
    # Lichtblick (the open-source Foxglove Studio fork) reads its own key, with no fallback.
    assert {p: c["lichtblickPanelTitle"] for p, c in panels.items()} == titles
    assert titles["Plot!gait"].startswith("gait diagram")
    assert titles["Plot!attitude"].startswith("attitude")
    assert titles["Plot!lateness"].startswith("loop lateness")


def test_every_plotted_path_is_a_number_the_live_view_serves() -> None:
    panels = layout()["configById"]
    plotted = {p: [s["value"] for s in c["paths"]] for p, c in panels.items()
               if p.startswith("Plot!")}
    assert plotted["Plot!gait"] == [f"/gait.lane[{i}]" for i in range(6)]  # up to six legs
    assert plotted["Plot!attitude"] == [f"/tick.attitude.{a}" for a in ("roll", "pitch", "yaw")]
    assert plotted["Plot!lateness"] == ["/tick.lateness_us"]
    for paths in plotted.values():
        for path in paths:
            assert field_schema(path)["type"] == "number", path


def test_the_3d_view_draws_the_urdf_topic_and_follows_base_link() -> None:
    view = layout()["configById"]["3D!gaitd"]
    assert view["followTf"] == BASE_LINK and view["followMode"] == "follow-pose"
    assert set(view["topics"]) <= set(LIVE_CHANNELS)
    assert view["topics"]["/robot_description"]["visible"] is True
    assert LIVE_CHANNELS["/robot_description"]["title"] == "std_msgs/String"  # what 3D reads
    log = layout()["configById"]["RosOut!log"]
    assert LIVE_CHANNELS[log["topicToRender"]]["title"] == "foxglove.Log"


def test_a_path_the_live_view_does_not_serve_is_caught() -> None:
    for bad in ("/odom.x", "/tick.attitude.heading", "/tick.lateness_us[0]", "tick.t"):
        try:
            field_schema(bad)
        except AssertionError:
            continue
        raise AssertionError(f"{bad} passed")
