"""Bag playback without ROS: topic selection and remaps, the absolute schedule, pause,
resume and rate changes of the playback time, latched topics before the start, loops
and the status and summary lines."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from bag_helpers import STRING, Messages

from nutation_sim.bag import BagReader, BagWriter, Qos, SchemaStore
from nutation_sim.bag.playback import (
    Playback,
    absolute,
    one_line,
    parse_remaps,
    select_topics,
    type_mismatch,
)
from nutation_sim.errors import ParameterError

T0 = 1_700_000_000 * 10**9  # bag start [ns]
MS = 1_000_000


@pytest.fixture()
def bag(tmp_path: Path, schema_store: SchemaStore, messages: Messages) -> Callable[..., Path]:
    """Factory: a bag of String messages, (topic, log time offset [ns]) each."""

    def make(entries: list[tuple[str, int]], latched: tuple[str, ...] = ()) -> Path:
        path = tmp_path / f"bag{len(list(tmp_path.iterdir()))}"
        with BagWriter(path, schemas=schema_store, chunk_size=512) as writer:
            for topic in dict.fromkeys(t for t, _ in entries):
                writer.add_topic(topic, STRING, qos=Qos.latched() if topic in latched else Qos())
            for i, (topic, dt) in enumerate(entries):
                writer.write(topic, messages.string(i), T0 + dt)
        return path

    return make


class Published:
    """What a playback hands over: (topic, data, monotonic time)."""

    def __init__(self, stop_after: int | None = None, playback: Any = None) -> None:
        self.items: list[tuple[str, bytes, float]] = []
        self.stop_after = stop_after
        self.playback = playback

    def __call__(self, topic: str, data: bytes) -> None:
        self.items.append((topic, data, time.monotonic()))
        if self.stop_after is not None and len(self.items) >= self.stop_after:
            self.playback.stop()

    @property
    def topics(self) -> list[str]:
        return [t for t, _, _ in self.items]


def test_select_topics() -> None:
    assert select_topics(["/a", "/b"], None) == ["/a", "/b"]
    assert select_topics(["/a", "/b"], []) == ["/a", "/b"]
    assert select_topics(["/a", "/b"], ["b", ""]) == ["/b"]
    with pytest.raises(ParameterError, match="topics: the bag has no /c; it has /a, /b"):
        select_topics(["/a", "/b"], ["c"])
    assert absolute("x") == "/x" and absolute("/x") == "/x"
    assert one_line("a\n  b\tc ") == "a b c"


def test_parse_remaps() -> None:
    def resolve(name: str) -> str:
        if " " in name:
            raise ValueError("no spaces")
        return absolute(name)

    assert parse_remaps(None, {"/a"}, resolve) == {}
    assert parse_remaps(["a:=b", "/c:=/d/e"], {"/a", "/c"}, resolve) == {"/a": "/b", "/c": "/d/e"}
    for rule, match in (
        ("a=b", "is not of the form from:=to"),
        (":=b", "is not of the form from:=to"),
        ("x:=b", "the bag has no topic /x"),
        ("a:=b c", "invalid topic name 'b c': no spaces"),
    ):
        with pytest.raises(ParameterError, match=match):
            parse_remaps([rule], {"/a"}, resolve)


def test_type_mismatch(schema_store: SchemaStore) -> None:
    installed = schema_store.get(STRING).type_hash
    assert type_mismatch(schema_store, "/a", STRING, "") is None
    assert type_mismatch(schema_store, "/a", STRING, installed) is None
    text = type_mismatch(schema_store, "/a", STRING, "RIHS01_00")
    assert text == (
        f"/a: the bag's {STRING} (RIHS01_00) differs from the installed definition "
        f"({installed}); subscribers may misread its messages"
    )
    assert type_mismatch(schema_store, "/a", "no_pkg/msg/Nothing", "RIHS01_00") is None


def test_messages_follow_the_recorded_timing_at_the_rate(bag: Callable[..., Path]) -> None:
    path = bag([("/a", 40 * MS * i) for i in range(6)])
    with BagReader(path) as reader:
        playback = Playback(reader, ["/a"], start_ns=reader.start_time_ns, rate=2.0)
        published = Published()
        start = time.monotonic()
        assert playback.run(published)
        status = playback.status(finished=True)
    # 20 ms apart at rate 2; the schedule is absolute, so lateness does not add up.
    offsets = [t - start for _, _, t in published.items]
    assert published.topics == ["/a"] * 6 and playback.published == 6 == len(offsets)
    for i, offset in enumerate(offsets):
        assert 0.020 * i - 0.005 <= offset < 0.020 * i + 0.5  # never early; late under load
    assert playback.loops == 1 and playback.lateness_max < 0.5
    assert playback.summary({"/a": 6}).startswith(
        f"played 6 messages (/a 6) from {path}, 1 pass(es) at rate 2; lateness mean "
    )
    assert re.fullmatch(r"finished at 0\.[2-9]\d\d s, 6 messages published", status), status


def test_pause_resume_and_rate_move_the_playback_time(bag: Callable[..., Path]) -> None:
    now = [100.0]
    path = bag([("/a", 0), ("/a", 3600 * 10**9)])
    with BagReader(path) as reader:
        playback = Playback(
            reader, ["/a"], start_ns=reader.start_time_ns, paused=True, monotonic=lambda: now[0]
        )
        published = Published()
        thread = threading.Thread(target=lambda: playback.run(published))
        thread.start()
        try:
            assert playback.status(finished=False) == "paused at 0.000 s, 0 messages published"
            assert playback.time_ns == reader.start_time_ns
            assert playback.resume() and not playback.resume()
            deadline = time.monotonic() + 10.0
            while not published.items and time.monotonic() < deadline:
                time.sleep(0.001)
            assert published.topics == ["/a"]  # the first message was due at once
            now[0] += 0.5
            assert playback.time_ns == reader.start_time_ns + 500 * MS
            assert playback.pause() and not playback.pause()
            now[0] += 10.0
            assert playback.time_ns == reader.start_time_ns + 500 * MS
            playback.resume()
            playback.rate = 4.0  # from the current playback time on
            now[0] += 1.0
            assert playback.time_ns == reader.start_time_ns + 4500 * MS
            assert playback.rate == 4.0
        finally:
            playback.stop()
            thread.join(timeout=10.0)
    assert not thread.is_alive() and playback.stopped and published.topics == ["/a"]


def test_latched_topics_start_with_their_last_earlier_message(bag: Callable[..., Path]) -> None:
    entries = [("/l", 0), ("/v", 1 * MS), ("/l", 2 * MS), ("/v", 3 * MS), ("/v", 6 * MS)]
    path = bag(entries, latched=("/l",))
    with BagReader(path) as reader:
        data = {rec.log_time_ns - T0: rec.data for rec in reader.records()}
        playback = Playback(reader, ["/l", "/v"], start_ns=T0 + 3 * MS, rate=100.0)
        published = Published()
        assert playback.run(published, latched=["/l"])
    assert [(t, d) for t, d, _ in published.items] == [
        ("/l", data[2 * MS]),
        ("/v", data[3 * MS]),
        ("/v", data[6 * MS]),
    ]
    assert playback.published == 3


def test_loop_until_stopped_and_ticks(bag: Callable[..., Path]) -> None:
    path = bag([("/a", 0), ("/a", 10 * MS)])
    with BagReader(path) as reader:
        playback = Playback(
            reader, ["/a"], start_ns=reader.start_time_ns, loop=True, clock_period=0.002
        )
        published = Published(stop_after=5, playback=playback)
        ticks: list[int] = []
        assert not playback.run(published, tick=ticks.append)
    assert playback.loops == 2 and playback.published == 5
    # A tick at each pass's start, then every 2 ms while waiting for the next message.
    assert len(ticks) >= 2 and all(t >= T0 for t in ticks)


def test_wait_for_polls_until_nothing_is_missing_or_the_timeout(bag: Callable[..., Path]) -> None:
    path = bag([("/a", 0)])
    with BagReader(path) as reader:
        playback = Playback(reader, ["/a"], start_ns=reader.start_time_ns)
        calls = [0]

        def missing() -> list[str]:
            calls[0] += 1
            return ["/a"] if calls[0] < 3 else []

        assert playback.wait_for(missing, 10.0) == [] and calls[0] == 3
        assert playback.wait_for(lambda: ["/a"], 0.03) == ["/a"]
        playback.stop()
        assert playback.wait_for(lambda: ["/a"], 10.0) == []
