"""`nutation-sim bag fix-schemas`: bags with legacy schemas (``MSG: pkg/msg/Type``)
read, and are rewritten (in place, crash-safe, or into a copy) so that Foxglove
decodes them, message for message identical, nothing else changed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import pytest
from foxglove_stack import (
    LegacyStore,
    assert_complete,
    assert_same_messages,
    decode,
    legacy_text,
    write_sim_bag,
)

from nutation_sim.bag import BagReader, BagWriteError, SchemaStore
from nutation_sim.bag import fix_schemas as fix_module
from nutation_sim.bag.fix_schemas import fix_bag_schemas, is_legacy_schema
from nutation_sim.cli.main import main as cli_main

SUITE_TYPES = (
    "nutation_msgs/msg/DamperState",
    "sensor_msgs/msg/Imu",
    "nutation_msgs/msg/DecayPrediction",
)


def digest(path: Path) -> dict[str, str]:
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def contents(bag: Path) -> dict[str, Any]:
    """Everything but the schema texts, as the suite's reader sees it."""
    with BagReader(bag) as reader:
        return {
            "records": [
                (r.topic, r.type, r.log_time_ns, r.publish_time_ns, bytes(r.data))
                for r in reader.records()
            ],
            "metadata": reader.metadata_records(),
            "topics": [
                (t.name, t.type, t.message_count, t.offered_qos_profiles, t.type_hash)
                for t in reader.topics
            ],
            "custom_data": reader.custom_data,
        }


def schemas(bag: Path) -> dict[str, str]:
    with BagReader(bag) as reader:
        return {name: d.text for name, d in reader.definitions.items()}


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = cli_main(["bag", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture()
def legacy_bag(tmp_path: Path) -> Path:
    bag = tmp_path / "legacy"
    write_sim_bag(bag, LegacyStore())
    texts = schemas(bag)
    assert sorted(texts) == sorted(SUITE_TYPES)
    assert all(is_legacy_schema("ros2msg", t) for t in texts.values())
    return bag


def test_legacy_bag_reads(legacy_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with BagReader(legacy_bag) as reader:
        decoded = list(reader.messages(raw=False))
    assert len(decoded) == sum(t[2] for t in contents(legacy_bag)["topics"]) > 400
    assert decoded[1].data.header.frame_id == "body"
    code, out, _ = run_cli(capsys, "info", str(legacy_bag), "--json")
    assert code == 0
    assert {t["name"] for t in json.loads(out)["topics"]} == {
        "/damper_state",
        "/imu",
        "/decay_prediction",
    }


def test_dry_run_writes_nothing(legacy_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = digest(legacy_bag)
    code, out, err = run_cli(capsys, "fix-schemas", str(legacy_bag), "--dry-run", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["changed"] is True and report["dry_run"] is True
    (entry,) = report["files"]
    assert {s["type"]: s["action"] for s in entry["schemas"]} == dict.fromkeys(
        SUITE_TYPES, "to rewrite"
    )
    assert digest(legacy_bag) == before
    assert sorted(p.name for p in legacy_bag.parent.iterdir()) == ["legacy"]


def test_copy_decodes_in_foxglove_message_for_message(
    node: str, legacy_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before, kept = digest(legacy_bag), contents(legacy_bag)
    copy = tmp_path / "fixed"
    code, out, err = run_cli(capsys, "fix-schemas", str(legacy_bag), "--out", str(copy))
    assert code == 0, err
    assert "3 schema(s) rewritten" in out
    assert digest(legacy_bag) == before  # the original is left as it was
    assert (copy / "metadata.yaml").read_bytes() == (legacy_bag / "metadata.yaml").read_bytes()
    assert contents(copy) == kept
    store = SchemaStore()
    assert schemas(copy) == {t: store.get(t).text for t in SUITE_TYPES}  # as written today
    decoded = decode(copy, node)
    written = assert_complete(decoded, copy)
    # Foxglove's decoding of the copy == the suite's decoding of the legacy bag, message
    # for message
    assert assert_same_messages(decoded, legacy_bag) == written


def test_in_place_is_complete_and_idempotent(
    node: str, legacy_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    kept, yaml = contents(legacy_bag), (legacy_bag / "metadata.yaml").read_bytes()
    code, out, err = run_cli(capsys, "fix-schemas", str(legacy_bag))
    assert code == 0, err
    assert "rewritten in rosbag2's layout in place" in out
    assert contents(legacy_bag) == kept
    assert (legacy_bag / "metadata.yaml").read_bytes() == yaml
    assert sorted(p.name for p in legacy_bag.iterdir()) == ["legacy_0.mcap", "metadata.yaml"]
    assert assert_complete(decode(legacy_bag, node), legacy_bag)
    after = digest(legacy_bag)
    code, out, _ = run_cli(capsys, "fix-schemas", str(legacy_bag))
    assert code == 0 and "nothing rewritten" in out
    assert digest(legacy_bag) == after


def test_a_failed_rewrite_leaves_the_original(
    legacy_bag: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Crash safety: the new file is complete and checked before it replaces the old."""
    before = digest(legacy_bag)

    def fail(*args: Any) -> None:
        raise BagWriteError("simulated failure after the temporary file was written")

    monkeypatch.setattr(fix_module, "_check", fail)
    with pytest.raises(BagWriteError, match="simulated"):
        fix_bag_schemas(legacy_bag)
    assert digest(legacy_bag) == before
    assert sorted(p.name for p in legacy_bag.iterdir()) == ["legacy_0.mcap", "metadata.yaml"]


@pytest.mark.ros
def test_attachments_metadata_and_channel_metadata_kept(node: str, tmp_path: Path) -> None:
    """A bare .mcap with what the suite's writer never writes: attachments, extra
    channel metadata keys, a schema-less channel; all of it survives."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    pytest.importorskip("rclpy", reason="rclpy is not importable (run through `make test`)")
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    store = SchemaStore()
    imu = "sensor_msgs/msg/Imu"
    source = tmp_path / "plain.mcap"
    with source.open("wb") as stream:
        writer = Writer(stream, chunk_size=2048)
        writer.start(profile="ros2", library="a legacy nutation_sim")
        schema = writer.register_schema(imu, "ros2msg", legacy_text(store, imu).encode())
        meta = {"offered_qos_profiles": "", "topic_type_hash": "", "note": "kept"}
        imu_channel = writer.register_channel("/imu", "cdr", schema, meta)
        raw_channel = writer.register_channel("/raw", "application/octet-stream", 0, {})
        for i in range(50):
            msg = Imu()
            msg.header.stamp.sec, msg.header.frame_id = i, "body"
            msg.angular_velocity.x = 0.1 * i
            data = serialize_message(msg)
            writer.add_message(imu_channel, 1000 + i, data, 2000 + i, sequence=i)
            writer.add_message(raw_channel, 1000 + i, bytes([i]) * i, 1000 + i, sequence=i)
        writer.add_attachment(5, 6, "notes.txt", "text/plain", b"launch notes")
        writer.add_metadata("rosbag2", {"ROS_DISTRO": "kilted"})
        writer.add_metadata("extra", {"k": "v"})
        writer.finish()
    fixed = tmp_path / "fixed.mcap"
    report = fix_bag_schemas(source, out=fixed)
    (entry,) = report.files
    assert (entry.messages, entry.metadata_records, entry.attachments) == (100, 2, 1)

    def dump(path: Path) -> dict[str, Any]:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            return {
                "header": (reader.get_header().profile, reader.get_header().library),
                "messages": [
                    (
                        c.topic,
                        c.message_encoding,
                        c.metadata,
                        m.log_time,
                        m.publish_time,
                        m.sequence,
                        m.data,
                    )
                    for _, c, m in reader.iter_messages(log_time_order=False)
                ],
                "attachments": [
                    (a.name, a.media_type, a.create_time, a.log_time, a.data)
                    for a in reader.iter_attachments()
                ],
                "metadata": [(m.name, m.metadata) for m in reader.iter_metadata()],
            }

    assert dump(fixed) == dump(source)
    with BagReader(fixed) as reader:
        assert reader.definitions[imu].text == store.get(imu).text
    decoded = decode(fixed, node)
    assert decoded.errors == ["channel /raw has no schema"]  # raw bytes: nothing to decode
    assert decoded.decoded_count("/imu") == 50
    assert decoded.channels["/imu"]["errors"] == []


def test_bad_input_one_line_exit_2(
    legacy_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_cli(capsys, "fix-schemas", str(tmp_path / "missing"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    (tmp_path / "taken").mkdir()
    code, _, err = run_cli(capsys, "fix-schemas", str(legacy_bag), "--out", str(tmp_path / "taken"))
    assert code == 2 and "already exists" in err
    mcap = legacy_bag / "legacy_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    before = digest(legacy_bag)
    code, _, err = run_cli(capsys, "fix-schemas", str(legacy_bag))
    assert code == 2 and "recover" in err and len(err.strip().splitlines()) == 1
    assert digest(legacy_bag) == before
