"""Bags rosbag2 itself wrote (../shared/fixtures/rosbag2): right types and counts."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from nutation_sim.bag import BagReader, bag_info, recover_bag

EXPECTED = {
    "talker": {
        "/topic": ("std_msgs/msg/String", 10),
        "/rosout": ("rcl_interfaces/msg/Log", 10),
        "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", 0),
    },
    "cdr_test": {
        "/array_topic": ("test_msgs/msg/Arrays", 4),
        "/test_topic": ("test_msgs/msg/BasicTypes", 3),
    },
    "wbag": {
        name: ("std_msgs/msg/String", count)
        for name, count in {
            "HHH": 726,
            "GGG": 731,
            "FFF": 772,
            "EEE": 804,
            "CCC": 742,
            "DDD": 753,
            "BBB": 742,
            "AAA": 804,
        }.items()
    },
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_fixture_topics_types_counts(fixtures_dir: Path, name: str) -> None:
    with BagReader(fixtures_dir / name) as reader:
        assert reader.metadata is not None
        topics = {t.name: (t.type, t.message_count) for t in reader.topics}
        assert topics == EXPECTED[name]
        metadata_counts = {t.name: t.message_count for t in reader.metadata.topics}
        assert {k: v[1] for k, v in topics.items()} == metadata_counts
        assert reader.message_count == reader.metadata.message_count
        messages = list(reader.messages(raw=False))  # decoded with the bag's own schemas
    assert len(messages) == sum(c for _, c in EXPECTED[name].values())
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)


def test_wbag_spans_five_files(fixtures_dir: Path) -> None:
    with BagReader(fixtures_dir / "wbag") as reader:
        assert [p.name for p in reader.files] == [f"wbag_{k}.mcap" for k in range(5)]
        per_topic: dict[str, int] = {}
        for topic, typ, _, msg in reader.messages(raw=False):
            assert typ == "std_msgs/msg/String"
            assert msg.data.startswith("Hello, world!")
            per_topic[topic] = per_topic.get(topic, 0) + 1
        assert sum(per_topic.values()) == 6074
        # rosbag2 (this old version) wrote the last file's time range into metadata.yaml
        assert any("time range" in w for w in reader.warnings)


def test_fixture_contents(fixtures_dir: Path) -> None:
    with BagReader(fixtures_dir / "talker") as reader:
        strings = [m.data.data for m in reader.messages(["/topic"], raw=False)]
        assert strings[0] == "Hello, world! 0" and len(strings) == 10
        qos = {t.name: t.offered_qos_profiles for t in reader.topics}
        assert qos["/rosout"][0].durability == "transient_local"
        assert qos["/rosout"][0].lifespan == (10, 0)
    with BagReader(fixtures_dir / "cdr_test") as reader:
        basic = [m.data for m in reader.messages(["/test_topic"], raw=False)]
        assert [b.int32_value for b in basic] == [123, 123, 123]
        arrays = next(reader.messages(["/array_topic"], raw=False)).data
        assert list(arrays.string_values) == ["Complex Hello1", "Complex Hello2", "Complex Hello3"]


def test_fixture_info_and_recover_leave_them_alone(fixtures_dir: Path, tmp_path: Path) -> None:
    info = bag_info(fixtures_dir / "wbag").to_dict()
    assert info["message_count"] == 6074 and len(info["files"]) == 5
    assert not info["truncated"]
    copy = tmp_path / "talker"
    shutil.copytree(fixtures_dir / "talker", copy)
    report = recover_bag(copy)
    assert not report.changed and report.messages_recovered == 20
    assert sorted(p.name for p in copy.iterdir()) == ["metadata.yaml", "talker.mcap"]
