"""Recording without ROS: the topic selection, the counts per topic (sequence gaps,
a missed start, what cannot be checked, write failures), the first write error, the
run info, the diagnostics status and the closing summary."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import pytest
from bag_helpers import STRING, Messages

from nutation_sim.bag import BagReader, BagWriter, Qos, SchemaStore, read_run_info
from nutation_sim.bag.errors import BagWriteError
from nutation_sim.bag.recording import Recording, RecordingStatus, TopicSelection, TopicStats
from nutation_sim.errors import ParameterError


class Log:
    """Collects what a recording logs, by level."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, message: str, /) -> object:
        self.lines.append(("info", message))
        return None

    def warning(self, message: str, /) -> object:
        self.lines.append(("warning", message))
        return None

    def error(self, message: str, /) -> object:
        self.lines.append(("error", message))
        return None

    def of(self, level: str) -> list[str]:
        return [m for lvl, m in self.lines if lvl == level]


def _info(
    seq: int | None = None, gid: bytes = b"p1", source: int = 0, received: int = 0
) -> dict[str, Any]:
    info: dict[str, Any] = {"source_timestamp": source, "received_timestamp": received}
    if seq is not None:
        info["publication_sequence_number"] = seq
        info["publisher_gid"] = {"data": gid}
    return info


@pytest.fixture()
def recording(tmp_path: Path, schema_store: SchemaStore) -> tuple[Recording, Log]:
    writer = BagWriter(tmp_path / "rec", schemas=schema_store, chunk_interval=0.0)
    writer.start()
    log = Log()
    return Recording(writer, log), log


def _add(rec: Recording, schema_store: SchemaStore, name: str = "/a", **kw: Any) -> TopicStats:
    stats = rec.add_topic(
        name,
        STRING,
        qos=[Qos()],
        schema=schema_store.get(STRING),
        offered_hashes=kw.get("offered_hashes", []),
        qos_text="reliable/volatile",
        publishers=kw.get("publishers", ()),
    )
    assert stats is not None
    return stats


def test_sequence_gaps_are_counted_per_publisher() -> None:
    stats = TopicStats(name="/a", type=STRING)
    for seq, gid in ((1, b"p1"), (2, b"p1"), (5, b"p1"), (1, b"p2"), (4, b"p1"), (3, b"p2")):
        stats.count(_info(seq, gid))
    stats.count(_info())  # no sequence number: counted, no gap, not checked
    assert (stats.received, stats.gaps) == (7, 3)
    assert (stats.out_of_order, stats.unsequenced) == (1, 1)
    stats.middleware_lost, stats.write_failed = 2, 1
    assert stats.lost == 4  # gaps and middleware reports overlap: the larger counts
    stats.middleware_lost = 5
    assert stats.lost == 6


def test_a_missed_start_counts_for_publishers_that_appeared_while_recording() -> None:
    # p1 was on the graph when the topic was subscribed: what it sent before its first
    # message here (sequence numbers 1 to 9) may predate the match: not checked.
    # p2 appeared later: its first 3 messages were sent while recording: lost.
    stats = TopicStats(name="/a", type=STRING, known_publishers=frozenset({b"p1"}))
    for seq, gid in ((10, b"p1"), (11, b"p1"), (4, b"p2"), (5, b"p2"), (7, b"p2")):
        stats.count(_info(seq, gid))
    assert stats.publishers[b"p1"].preexisting and not stats.publishers[b"p2"].preexisting
    assert (stats.gaps, stats.lost_at_start, stats.unchecked_at_start) == (1, 3, 9)
    assert stats.lost == 4
    # An rmw without sequence numbers gives None (rclpy) or UINT64_MAX (rmw's value).
    stats.count(_info(2**64 - 1, b"p3"))
    stats.count(_info(0, b"p3"))
    assert stats.unsequenced == 2 and b"p3" not in stats.publishers
    assert stats.describe() == (
        f"  /a ({STRING}): received 7, written 0, lost 4 (sequence gaps 1, at the start 3, "
        "middleware-reported 0, write failures 0); sequence numbers checked for 2 publishers\n"
        "    not checked: 9 sent before the first one received by publishers already "
        "publishing when the topic was subscribed; 2 received without a sequence number "
        "of a known publisher (losses around them unknown)"
    )


def test_without_publisher_gids_sequences_are_checked_while_one_publisher_sends() -> None:
    # rclpy before Kilted gives sequence numbers without the publisher's gid.
    stats = TopicStats(name="/a", type=STRING)
    for seq in (3, 4, 6):  # the publisher the topic was subscribed for
        stats.count({"publication_sequence_number": seq})
    for seq in (2, 3):  # numbers that start again: a new publisher, 1 lost at its start
        stats.count({"publication_sequence_number": seq})
    assert (stats.gaps, stats.lost_at_start, stats.unchecked_at_start) == (1, 1, 2)
    assert stats.lost == 2 and len(stats.ended) == 1
    stats.several_publishers = True  # two at once: whose number it is is unknown
    stats.count({"publication_sequence_number": 9})
    assert stats.unsequenced == 1 and stats.lost == 2


def test_topic_selection() -> None:
    def resolve(name: str) -> str:
        return name if name.startswith("/") else "/ns/" + name

    default = TopicSelection(None, resolve=resolve, default=("a", "b"))
    assert default.explicit == {"/ns/a", "/ns/b"}
    assert default.selected("/ns/a") and not default.selected("/other")
    assert default.describe() == "/ns/a, /ns/b"
    # A regex or all replaces the default; hidden topics only when named.
    wide = TopicSelection(
        ["_hidden/x"], regex="^/ns/", exclude_regex="secret", record_all=True, resolve=resolve
    )
    assert wide.explicit == {"/ns/_hidden/x"}
    assert wide.selected("/anything") and wide.selected("/ns/_hidden/x")
    assert not wide.selected("/_private") and not wide.selected("/ns/secret")
    assert wide.describe() == (
        "/ns/_hidden/x; topics matching '^/ns/'; all topics, excluding 'secret'"
    )
    matching = TopicSelection(None, regex="imu$", default=("a",))
    assert matching.explicit == set() and matching.selected("/x/imu")
    assert not matching.selected("/x/imu2")


def test_invalid_selections_are_parameter_errors() -> None:
    with pytest.raises(ParameterError, match="regex: invalid regular expression '\\('"):
        TopicSelection(None, regex="(")
    with pytest.raises(ParameterError, match="exclude_regex: invalid regular expression"):
        TopicSelection(None, exclude_regex="[")

    def refuse(name: str) -> str:
        raise ValueError(f"bad name {name}")

    with pytest.raises(ParameterError, match="topics: invalid topic name: bad name 1x"):
        TopicSelection(["1x"], resolve=refuse)


def test_messages_are_written_and_counted(
    recording: tuple[Recording, Log], schema_store: SchemaStore, messages: Messages
) -> None:
    rec, log = recording
    stats = _add(rec, schema_store, offered_hashes=["RIHS01_11", "RIHS01_11", "INVALID"])
    data = [messages.string(i) for i in range(3)]
    for i, d in enumerate(data):
        assert rec.record(stats, d, _info(i + 1, source=5_000 + i), 1_000 + i)
    assert rec.record(stats, data[0], _info(6), 1_010)  # 4, 5 never arrived
    assert (rec.received, rec.written, rec.lost) == (4, 4, 2)
    assert rec.summary(["/a", "/never"]) == (
        f"bag {rec.writer.path}: 4 of 4 received messages written, 2 lost, on 1 topics\n"
        f"  /a ({STRING}): received 4, written 4, lost 2 (sequence gaps 2, at the start 0, "
        "middleware-reported 0, write failures 0); sequence numbers checked for 1 publisher\n"
        "  never seen: /never\n"
        "  not checked: what a publisher sent after its last message received here "
        "(a subscriber cannot see a publisher's end)"
    )
    rec.finish()
    rec.finish()  # idempotent
    assert rec.closed and not rec.record(stats, data[0], _info(), 2_000)
    assert log.of("warning")[-1].endswith("\n  bag complete")  # a loss: a warning
    with BagReader(rec.writer.path) as reader:
        assert [r.data for r in reader.records()] == [*data, data[0]]
        (topic,) = reader.topics
        assert topic.type_hash == "RIHS01_11"  # the publishers agree on one


def test_the_installed_hash_when_publishers_disagree(
    recording: tuple[Recording, Log], schema_store: SchemaStore
) -> None:
    rec, log = recording
    _add(rec, schema_store, offered_hashes=["RIHS01_11", "RIHS01_22"])
    rec.finish()
    with BagReader(rec.writer.path) as reader:
        assert reader.topics[0].type_hash == schema_store.get(STRING).type_hash
    assert log.of("info")[-1].endswith("\n  bag complete")  # nothing lost


def test_a_refused_topic_is_skipped_and_reported_once(
    recording: tuple[Recording, Log], schema_store: SchemaStore
) -> None:
    rec, log = recording
    _add(rec, schema_store)
    definition = schema_store.get(STRING)
    for _ in range(2):
        other = rec.add_topic(
            "/a", "std_msgs/msg/Int32", qos=[], schema=definition, offered_hashes=[], qos_text=""
        )
        assert other is None
    assert len(log.of("warning")) == 1 and log.of("warning")[0].startswith("not recording /a: ")
    rec.skip("/b", "it has several types")
    rec.skip("/b", "it has several types")
    rec.skip("/b", "another reason")
    assert log.of("warning")[1:] == [
        "not recording /b: it has several types",
        "not recording /b: another reason",
    ]


def test_after_a_write_error_messages_count_as_lost(
    recording: tuple[Recording, Log],
    schema_store: SchemaStore,
    messages: Messages,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rec, log = recording
    stats = _add(rec, schema_store)
    assert rec.record(stats, messages.string(0), _info(), 1)

    def full(*args: Any, **kwargs: Any) -> None:
        raise BagWriteError("No space left on device")

    monkeypatch.setattr(rec.writer, "write", full)
    for i in range(3):
        assert not rec.record(stats, messages.string(i), _info(), 2 + i)
    assert (stats.received, stats.written, stats.write_failed) == (4, 1, 3)
    assert log.of("error") == [
        "recording stopped: No space left on device. Further messages are counted as lost."
    ]
    assert rec.failure is not None and rec.lost == 3 + rec.lost_buffered
    rec.flush()  # nothing more after the error
    rec.finish()
    assert log.of("warning")[-1].endswith(
        "\n  bag incomplete (write error; run `nutation-sim bag recover`)"
    )


def test_run_info_is_stored_once_or_reported(
    recording: tuple[Recording, Log], schema_store: SchemaStore
) -> None:
    rec, log = recording
    _add(rec, schema_store, "/decay_prediction")

    def fails() -> tuple[dict[str, Any], dict[str, Any]]:
        raise ParameterError("the DecayPrediction holds NaN or infinite values")

    rec.store_run_info("/decay_prediction", fails)
    assert rec.run_info_written
    assert log.of("warning") == [
        "run info from /decay_prediction not stored: "
        "the DecayPrediction holds NaN or infinite values"
    ]
    rec.store_run_info("/decay_prediction", lambda: ({"spin_rate": 2.0}, {"t_hat": 5.0}))
    assert log.of("info") == ["run info stored from /decay_prediction"]
    rec.finish()
    with BagReader(rec.writer.path) as reader:
        info = read_run_info(reader)
    assert info is not None and info.parameters == {"spin_rate": 2.0}
    assert re.search(r"0 of 0 received messages written, 0 lost", log.of("info")[-1])


def _values(status: RecordingStatus) -> dict[str, str]:
    return dict(status.values)


def test_status_reports_counts_lag_losses_and_write_errors(
    recording: tuple[Recording, Log],
    schema_store: SchemaStore,
    messages: Messages,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rec, _ = recording
    stats = _add(rec, schema_store, publishers=[b"p1"])
    now = time.time_ns()
    for i in range(3):  # received by the middleware 0.2 s before the write
        assert rec.record(stats, messages.string(i), _info(i + 1, received=now - 200_000_000), 1)
    rec.note_queue(3)
    rec.writer.flush()  # a chunk compressed and written: its time is reported
    ok = rec.status(queue_depth=1000)
    values = _values(ok)
    assert (ok.level, ok.message) == (0, "recording")
    assert values["messages received"] == values["messages written"] == "3"
    assert values["messages lost"] == values["messages not checked for loss"] == "0"
    assert values["queue backlog, largest in the period [messages]"] == "3"
    assert values["subscription queue depth [messages]"] == "1000"
    assert 0.2 <= float(values["write latency, largest in the period [s]"]) < 30.0
    assert 0.2 <= float(values["write latency, mean in the period [s]"]) < 30.0
    assert float(values["longest chunk write in the period [s]"]) > 0.0
    # A new period: nothing happened in it.
    quiet = _values(rec.status(queue_depth=1000))
    assert quiet["messages received in the period"] == "0"
    assert quiet["queue backlog, largest in the period [messages]"] == "0"
    assert quiet["longest chunk write in the period [s]"] == "0.000000"
    # A queue more than half full: lagging, a warning before anything is lost.
    rec.note_queue(600)
    lagging = rec.status(queue_depth=1000)
    assert (lagging.level, lagging.message) == (
        1,
        "lagging: messages wait in the subscription queue",
    )
    # A sequence gap: a warning in that period only.
    assert rec.record(stats, messages.string(9), _info(10), 2)
    losing = rec.status(queue_depth=1000)
    assert (losing.level, losing.message) == (1, "6 messages lost since the last report")
    assert _values(losing)["messages lost"] == "6"
    assert rec.status(queue_depth=1000).level == 0

    def full(*args: Any, **kwargs: Any) -> None:
        raise BagWriteError("No space left on device")

    monkeypatch.setattr(rec.writer, "write", full)
    assert not rec.record(stats, messages.string(0), _info(11), 3)
    failed = rec.status(queue_depth=1000)
    assert failed.level == 2 and failed.message == "write error: No space left on device"
