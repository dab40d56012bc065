"""The Foxglove layout in tools/foxglove: its structure, and the topics and fields it
plots, resolved in messages decoded by Foxglove's stack.

The layout is the JSON Foxglove (and Lichtblick) export and import: ``configById``
(panel id ``Type!name`` -> panel config), ``layout`` (a tree of splits whose leaves
are panel ids), ``userNodes`` (user scripts), ``globalVariables`` and
``playbackConfig``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

LAYOUT = Path(__file__).resolve().parents[2] / "tools" / "foxglove" / "nutation-sim.layout.json"
PANEL_TYPES = {"Plot", "RawMessages", "3D"}
#: What a 3D panel shows of each marker topic: visualization_msgs/MarkerArray.
SCENE_SCHEMA = "visualization_msgs/msg/MarkerArray"
#: Marker namespaces the dynamics node publishes (nutation_sim.nodes._markers).
SCENE_NAMESPACES = {"body", "rail", "slider", "trace", "momentum"}
TIMESTAMP_METHODS = {"receiveTime", "headerStamp"}


def load_layout() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(LAYOUT.read_text())
    return data


def leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) == {"direction", "splitPercentage", "first", "second"}, node
    assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    return leaves(node["first"]) + leaves(node["second"])


def scripts(layout: dict[str, Any]) -> dict[str, tuple[list[str], list[str]]]:
    """Script output topic -> (its input topics, the input fields it reads)."""
    out = {}
    for script in layout["userNodes"].values():
        source = script["sourceCode"]
        inputs = json.loads(re.search(r"export const inputs = (\[.*?\]);", source).group(1))  # type: ignore[union-attr]
        output = re.search(r'export const output = "([^"]+)";', source).group(1)  # type: ignore[union-attr]
        fields = re.search(r"const \{ ([a-z_, ]+) \} = event\.message;", source).group(1)  # type: ignore[union-attr]
        out[output] = (inputs, [f.strip() for f in fields.split(",")])
    return out


def message_paths(layout: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(panel id, topic, field path) of every series and topic the panels reference."""
    out = []
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            for series in config["paths"]:
                topic, _, path = series["value"].partition(".")
                out.append((panel_id, topic, path))
        elif panel_id.startswith("RawMessages!"):
            out.append((panel_id, config["topicPath"], ""))
    return out


def resolve(message: dict[str, Any], path: str) -> Any:
    value: Any = message
    for name in path.split(".") if path else []:
        assert isinstance(value, dict) and name in value, f"no field {name!r} in {path!r}"
        value = value[name]
    return value


def check_paths_in(decoded_messages: dict[str, list[dict[str, Any]]]) -> int:
    """Every topic and field the layout names exists in ``decoded_messages`` (a demo
    bag as Foxglove decoded it), numeric where it is plotted; script outputs are
    checked through the fields of their inputs. Returns the number of paths checked."""
    layout = load_layout()
    outputs = scripts(layout)
    checked = 0
    for panel_id, topic, path in message_paths(layout):
        if topic in outputs:
            inputs, fields = outputs[topic]
            for source in inputs:
                first = decoded_messages[source][0]["message"]
                for name in fields:
                    resolve(first, name)
                    checked += 1
            continue
        assert topic in decoded_messages, f"{panel_id}: no topic {topic} in the bag"
        value = resolve(decoded_messages[topic][0]["message"], path)
        if panel_id.startswith("Plot!"):
            assert isinstance(value, (int, float)) and not isinstance(value, bool), (
                f"{panel_id}: {topic}.{path} is not a number: {value!r}"
            )
        checked += 1
    return checked


def scene_topics(layout: dict[str, Any]) -> list[tuple[str, str]]:
    """(panel id, topic) of every topic a 3D panel shows."""
    return [
        (panel_id, topic)
        for panel_id, config in layout["configById"].items()
        if panel_id.startswith("3D!")
        for topic, settings in config["topics"].items()
        if settings.get("visible", True)
    ]


def check_scene_topics_in(decoded_messages: dict[str, list[dict[str, Any]]]) -> int:
    """Every topic a 3D panel of the layout shows is in ``decoded_messages`` (a bag
    with the dynamics node's markers, as Foxglove decoded it), a MarkerArray of the
    node's namespaces in the frame the panel follows. Returns the topics checked."""
    layout = load_layout()
    checked = 0
    for panel_id, topic in scene_topics(layout):
        assert topic in decoded_messages, f"{panel_id}: no topic {topic} in the bag"
        assert decoded_messages[topic][0]["schema"] == SCENE_SCHEMA, panel_id
        frame = layout["configById"][panel_id]["followTf"]
        for entry in decoded_messages[topic]:
            markers = entry["message"]["markers"]
            assert {m["ns"] for m in markers} <= SCENE_NAMESPACES, panel_id
            assert {m["header"]["frame_id"] for m in markers} == {frame}, panel_id
        checked += 1
    return checked
