"""Foxglove's own decoder stack from the tests: tools/foxglove/decode.js under node.

``decode(bag)`` runs @mcap/core's indexed reader, @foxglove/rosmsg (ros2: true) and
@foxglove/rosmsg2-serialization over every storage file of a bag and returns the
decoded messages by topic with the per-channel counts. ``plain()`` turns a
message decoded by anything else (rclpy, rosbags) into the same JSON shape, so a
test compares the two field by field, exactly.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import pytest

from nutation_sim.bag import BagReader, SchemaStore, normalize_type_name
from nutation_sim.bag.schemas import SEPARATOR, MessageDefinition

REPO_ROOT = Path(__file__).resolve().parents[2]
TOOLS = REPO_ROOT / "tools" / "foxglove"
DECODE_JS = TOOLS / "decode.js"
CONFIG = REPO_ROOT / "ros_ws" / "src" / "nutation_sim" / "config"


def node_or_skip() -> str:
    """The node executable, with the stack installed; skip (fail under CI=true) if not."""
    reason = os.environ.get("NUTATION_FOXGLOVE_SKIP", "")
    if reason:
        pytest.skip(f"Foxglove decoder tests skipped: {reason}")
    node = shutil.which("node")
    missing = ""
    if node is None:
        missing = "node is not on PATH (install Node.js >= 18 with npm, then `make setup`)"
    elif not (TOOLS / "node_modules" / "@foxglove" / "rosmsg2-serialization").is_dir():
        missing = f"{TOOLS}/node_modules is not installed (run `make setup`)"
    if missing:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI must decode with Foxglove's stack, but {missing}")
        pytest.skip(missing)
    assert node is not None
    return node


@dataclass
class Decoded:
    """What Foxglove's stack made of a bag."""

    messages: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    """Per topic, in file order: {"log_time", "publish_time", "message", ...}."""
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per topic, summed over files: announced, decoded, trailing_bytes, errors."""
    ok: bool = False

    def decoded_count(self, topic: str) -> int:
        return int(self.channels[topic]["decoded"])

    @property
    def errors(self) -> list[str]:
        return [e for c in self.channels.values() for e in c["errors"]]


def decode(bag: Path, node: str) -> Decoded:
    """Decode every storage file of ``bag`` (a directory or an .mcap) with decode.js."""
    with BagReader(bag) as reader:
        files = [str(p) for p in reader.files]
    proc = subprocess.run(
        [node, str(DECODE_JS), *files], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode in (0, 1), f"decode.js failed ({proc.returncode}): {proc.stderr}"
    lines = proc.stdout.splitlines()
    assert lines, proc.stderr
    out = Decoded()
    for line in lines[:-1]:
        entry = json.loads(line)
        out.messages.setdefault(entry["topic"], []).append(entry)
    summary = json.loads(lines[-1])["summary"]
    out.ok = bool(summary["ok"]) and proc.returncode == 0
    for f in summary["files"]:
        for topic, c in f["topics"].items():
            total = out.channels.setdefault(
                topic,
                {"schema": c["schema"], "announced": 0, "decoded": 0, "trailing_bytes": 0},
            )
            total.setdefault("errors", [])
            for key in ("announced", "decoded", "trailing_bytes"):
                total[key] += c[key]
            total["errors"] += c["errors"]
    return out


def plain(value: Any) -> Any:
    """A decoded message (rclpy, rosbags) as decode.js prints one: dicts, lists, numbers."""
    if hasattr(value, "get_fields_and_field_types"):  # an rclpy message
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if is_dataclass(value) and not isinstance(value, type):  # a rosbags message
        # rosbags declares the constants and __msgtype__ as ClassVar fields: not data
        return {
            f.name: plain(getattr(value, f.name))
            for f in fields(value)
            if not str(f.type).startswith("ClassVar")
        }
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return plain(value.tolist())
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    if isinstance(value, bool):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return str(value).replace("inf", "Infinity").replace("nan", "NaN")
    return value


def foxglove_plain(value: Any) -> Any:
    """decode.js's JSON with 64-bit integers (printed as strings) back as ints."""
    if isinstance(value, dict):
        return {k: foxglove_plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [foxglove_plain(v) for v in value]
    if isinstance(value, str) and value.lstrip("-").isdigit():
        return int(value)
    return value


def assert_same_messages(decoded: Decoded, bag: Path) -> dict[str, int]:
    """Every message of ``bag`` as Foxglove decoded it equals the suite reader's
    decoding (rosbags, from the same bytes), field by field; returns counts by topic."""
    counts: dict[str, int] = {}
    with BagReader(bag) as reader:
        for topic in reader.topics:
            mine = [m for m in reader.messages([topic.name], raw=False)]
            theirs = decoded.messages.get(topic.name, [])
            assert len(theirs) == len(mine) == topic.message_count, topic.name
            for ours, fox in zip(mine, theirs, strict=True):
                assert int(fox["log_time"]) == ours.log_time_ns
                assert foxglove_plain(fox["message"]) == _ints_as_ints(plain(ours.data)), (
                    f"{topic.name} at {ours.log_time_ns} ns differs"
                )
            counts[topic.name] = len(theirs)
    return counts


def _ints_as_ints(value: Any) -> Any:
    """Strings of digits in our decoding (string fields that hold only digits) are
    compared the way foxglove_plain reads them."""
    if isinstance(value, dict):
        return {k: _ints_as_ints(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_ints_as_ints(v) for v in value]
    if isinstance(value, str) and value.lstrip("-").isdigit():
        return int(value)
    return value


def assert_complete(decoded: Decoded, bag: Path) -> dict[str, int]:
    """Nothing refused, nothing left over, decoded == written for every channel."""
    assert decoded.errors == []
    assert decoded.ok
    with BagReader(bag) as reader:
        written = {t.name: t.message_count for t in reader.topics}
        assert reader.metadata is not None
        in_yaml = {t.name: t.message_count for t in reader.metadata.topics}
    assert written == in_yaml
    assert {t: c["decoded"] for t, c in decoded.channels.items()} == written
    assert all(c["announced"] == c["decoded"] for c in decoded.channels.values())
    assert all(c["trailing_bytes"] == 0 for c in decoded.channels.values())
    return written


def write_sim_bag(bag: Path, store: Any, duration: float = 2.0) -> None:
    """A simulated run written through SuiteBagWriter with ``store``'s schemas, as
    `simulate` writes one."""
    from nutation_sim.config.paramfile import load_parameters
    from nutation_sim.core import InitialState, predict, simulate
    from nutation_sim.suite.writer import SuiteBagWriter

    params, model, _ = load_parameters(CONFIG / "spin_table.yaml", "dynamics")
    initial = InitialState(q=0.0, r=0.2, y=0.0, y_dot=0.0)
    traj = simulate(params, model, initial, duration=duration, rate=100.0)
    prediction = predict(params, model, initial.r)
    with SuiteBagWriter(bag, schemas=store) as writer:
        writer.write_run(params, model, initial, prediction)
        writer.write_trajectory(traj, gyro_noise_density=1e-3, rate=100.0, seed=3)


# ------------------------------------------------------------------ legacy bags
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


def _first_use(type_name: str, body: str) -> list[str]:
    """The types a .msg text uses, in order of first use (the legacy order)."""
    package = type_name.split("/", 1)[0]
    found: list[str] = []
    for raw in body.splitlines():
        words = raw.split()
        if len(words) < 2 or words[0].startswith("#"):
            continue
        token = words[0].split("[", 1)[0]
        if token in _PRIMITIVES or "<=" in token:
            continue
        name = normalize_type_name(token if "/" in token else f"{package}/{token}")
        if name not in found:
            found.append(name)
    return found


def legacy_text(store: SchemaStore, type_name: str) -> str:
    """The legacy schema text: sections in order of first use, depth first,
    ``MSG: pkg/msg/Type``, no newline added before a delimiter."""
    root = normalize_type_name(type_name)
    order: list[str] = []
    parts = [store.body(root)]

    def visit(parent: str) -> None:
        for dep in _first_use(parent, store.body(parent)):
            if dep == root or dep in order:
                continue
            order.append(dep)
            parts.append(f"{SEPARATOR}\nMSG: {dep}\n{store.body(dep)}")
            visit(dep)

    visit(root)
    return "".join(parts)


class LegacyStore(SchemaStore):
    """A store that hands out the legacy texts, to write bags in the legacy layout."""

    def get(self, type_name: str) -> MessageDefinition:
        definition = super().get(type_name)
        return replace(definition, text=legacy_text(self, type_name))
