"""The player node: timing, rate, filter, remap, /clock, pause/resume, loop, latched
topics, a rosbag2-written bag, and the process's exit codes."""

from __future__ import annotations

import itertools
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from ament_index_python.packages import get_package_prefix
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from ros_harness import RosHarness
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger

from nutation_sim.bag import BagWriter, Qos
from nutation_sim.nodes.player import PlayerNode

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
T0 = 1_700_000_000 * 10**9  # bag start [ns]
MS = 1_000_000
STRING = "std_msgs/msg/String"
#: Arrival times must match the recorded timing / rate within this [s] for 90 % of the
#: messages, and every one within 3 x this: a loaded 2-core machine shared with other
#: test runs deschedules any process now and then for a few tens of milliseconds.
TOLERANCE = 0.020


def check_timing(errors: Sequence[float]) -> None:
    """|arrival - schedule| per message [s]: 90 % within TOLERANCE, all within 3 x."""
    ordered = sorted(abs(e) for e in errors)
    p90 = ordered[int(0.9 * (len(ordered) - 1))]
    assert p90 < TOLERANCE and ordered[-1] < 3 * TOLERANCE, (p90, ordered[-1], errors)


def write_bag(
    path: Path,
    messages: Sequence[tuple[str, int, str]],
    latched: Sequence[str] = (),
) -> list[tuple[str, int, bytes]]:
    """A bag of std_msgs/String messages (topic, log time, text); returns what it holds."""
    out = []
    with BagWriter(path, chunk_size=512) as bag:
        for topic in dict.fromkeys(t for t, _, _ in messages):
            bag.add_topic(topic, STRING, qos=Qos.latched() if topic in latched else Qos())
        for topic, t, text in messages:
            data = serialize_message(String(data=text))
            bag.write(topic, data, t)
            out.append((topic, t, data))
    return out


class Arrivals:
    """Raw messages of one topic with their monotonic arrival times."""

    def __init__(self, node: Any, topic: str, msg_type: Any = String, qos: Any = RELIABLE) -> None:
        self.items: list[tuple[float, bytes]] = []
        self.msg_type = msg_type
        self.sub = node.create_subscription(
            msg_type, topic, lambda d: self.items.append((time.monotonic(), d)), qos, raw=True
        )

    @property
    def times(self) -> list[float]:
        return [t for t, _ in self.items]

    @property
    def texts(self) -> list[str]:
        return [deserialize_message(d, self.msg_type).data for _, d in self.items]


def make_player(ros: RosHarness, bag: Path, **params: Any) -> PlayerNode:
    params.setdefault("wait_for_subscribers", True)
    overrides = [Parameter("bag", value=str(bag))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(
        PlayerNode(context=ros.context, shutdown_on_end=False, parameter_overrides=overrides)
    )


DELTAS_MS = (10, 45, 25, 70, 5, 30, 60, 15, 50, 20)


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_timing_and_bytes(ros: RosHarness, tmp_path: Path, rate: float) -> None:
    times = [T0]
    for i in range(23):
        times.append(times[-1] + DELTAS_MS[i % len(DELTAS_MS)] * MS)
    stored = write_bag(tmp_path / "timing", [("/chatter", t, f"m{i}") for i, t in enumerate(times)])
    got = Arrivals(ros.node("probe"), "/chatter")
    player = make_player(ros, tmp_path / "timing", rate=rate)
    ros.spin_until(player.finished.is_set, timeout=20.0, what="the end of playback")
    ros.spin_until(lambda: len(got.items) >= len(stored), what="every message")
    assert player.error is None
    assert [deserialize_message(d, String).data for _, d in got.items] == [
        f"m{i}" for i in range(len(times))
    ]
    arrived = [t - got.times[0] for t in got.times]
    expected = [(t - times[0]) / 1e9 / rate for t in times]
    # Scheduled against the start, not by sleeping deltas: no drift along the bag
    # (the last messages are as close to the schedule as the first) ...
    errors = [a - e for a, e in zip(arrived, expected, strict=True)]
    check_timing(errors)
    assert sorted(abs(e) for e in errors[-5:])[2] < TOLERANCE, errors
    # ... and each inter-arrival time is the recorded delta scaled by the rate.
    steps = [b - a for a, b in itertools.pairwise(arrived)]
    wanted = [b - a for a, b in itertools.pairwise(expected)]
    check_timing([s - w for s, w in zip(steps, wanted, strict=True)])


def test_filter_remap_and_clock(ros: RosHarness, tmp_path: Path) -> None:
    messages = []
    for i in range(10):
        messages.append(("/a", T0 + i * 40 * MS, f"a{i}"))
        messages.append(("/b", T0 + i * 40 * MS + 5 * MS, f"b{i}"))
    write_bag(tmp_path / "ab", messages)
    probe = ros.node("probe")
    renamed = Arrivals(probe, "/renamed")
    plain_a, plain_b = Arrivals(probe, "/a"), Arrivals(probe, "/b")
    clock = Arrivals(probe, "/clock", Clock, 100)
    player = make_player(
        ros, tmp_path / "ab", topics=["a"], remap=["/a:=renamed"], clock=True, clock_rate=50.0
    )
    ros.spin_until(player.finished.is_set, timeout=20.0, what="the end of playback")
    ros.spin_until(lambda: len(renamed.items) >= 10, what="the remapped topic")
    ros.spin_for(0.05)
    assert renamed.texts == [f"a{i}" for i in range(10)]
    assert plain_a.items == [] and plain_b.items == []
    ticks = [deserialize_message(d, Clock).clock for _, d in clock.items]
    ns = [c.sec * 10**9 + c.nanosec for c in ticks]
    assert len(ns) >= 10  # 50 Hz over 0.36 s, plus one at the start
    assert ns == sorted(ns)
    assert ns[0] >= T0 and ns[-1] <= T0 + 9 * 40 * MS + 40 * MS


def test_pause_resume_and_toggle_by_service(ros: RosHarness, tmp_path: Path) -> None:
    n, step = 30, 40 * MS
    write_bag(tmp_path / "pause", [("/chatter", T0 + i * step, f"m{i}") for i in range(n)])
    probe = ros.node("probe")
    got = Arrivals(probe, "/chatter")
    clients = {
        name: probe.create_client(Trigger, f"/{name}")
        for name in ("pause", "resume", "toggle_paused", "get_status")
    }
    player = make_player(ros, tmp_path / "pause", start_paused=True)
    ros.wait_matched(got.sub)
    ros.spin_for(0.2)
    assert got.items == [] and player.paused  # start_paused: nothing until resumed
    reply = ros.call(clients["toggle_paused"], Trigger.Request())
    assert reply.success and not player.paused, reply.message
    ros.spin_until(lambda: len(got.items) >= 8, what="some messages")

    reply = ros.call(clients["pause"], Trigger.Request())
    assert reply.success and reply.message.startswith("paused"), reply.message
    published, position = player.published_count, player.playback_time_ns
    ros.spin_until(lambda: len(got.items) >= published, what="messages in flight")
    ros.spin_for(0.3)  # paused: nothing more may come
    assert len(got.items) == published
    assert player.published_count == published and player.playback_time_ns == position
    assert "paused" in ros.call(clients["get_status"], Trigger.Request()).message

    resumed_at = time.monotonic()
    reply = ros.call(clients["resume"], Trigger.Request())
    assert reply.success and reply.message.startswith("resumed"), reply.message
    ros.spin_until(player.finished.is_set, timeout=20.0, what="the end of playback")
    ros.spin_until(lambda: len(got.items) >= n, what="every message")
    assert got.texts == [f"m{i}" for i in range(n)]  # none lost, none repeated
    # No jump on resume: the next message comes after the rest of its interval, and
    # the remaining ones keep their spacing.
    after = got.times[published:]
    assert after[0] - resumed_at <= step / 1e9 + 3 * TOLERANCE
    check_timing([b - a - step / 1e9 for a, b in itertools.pairwise(after)])
    assert "finished" in ros.call(clients["get_status"], Trigger.Request()).message


def test_loop_replays_from_the_start(ros: RosHarness, tmp_path: Path) -> None:
    write_bag(tmp_path / "loop", [("/chatter", T0 + i * 20 * MS, f"m{i}") for i in range(4)])
    got = Arrivals(ros.node("probe"), "/chatter")
    player = make_player(ros, tmp_path / "loop", loop=True, rate=2.0)
    ros.spin_until(lambda: len(got.items) >= 12, what="three passes")
    assert got.texts[:12] == [f"m{i % 4}" for i in range(12)]
    assert not player.finished.is_set()
    # rate is the one parameter that can change while playing; NaN is refused
    assert player.set_parameters([Parameter("rate", value=4.0)])[0].successful
    assert not player.set_parameters([Parameter("rate", value=float("nan"))])[0].successful
    n = len(got.items)
    ros.spin_until(lambda: len(got.items) >= n + 8, what="playing on at the new rate")


def test_start_offset_keeps_latched_topics(ros: RosHarness, tmp_path: Path) -> None:
    messages = [("/prediction", T0, "the prediction")]
    messages += [("/data", T0 + (i + 1) * 50 * MS, f"d{i}") for i in range(20)]
    write_bag(tmp_path / "offset", messages, latched=["/prediction"])
    probe = ros.node("probe")
    data = Arrivals(probe, "/data")
    player = make_player(ros, tmp_path / "offset", start_offset=0.5, topics=["/data"])
    ros.spin_until(player.finished.is_set, timeout=20.0, what="the end of playback")
    ros.spin_until(lambda: len(data.items) >= 11, what="the messages after the offset")
    assert data.texts == [f"d{i}" for i in range(9, 20)]  # log time >= start + 0.5 s

    # All topics: the latched one (before the offset) is published at the start and
    # stays available to late subscribers, as transient-local.
    player2 = make_player(ros, tmp_path / "offset", start_offset=0.9, wait_for_subscribers=False)
    ros.spin_until(player2.finished.is_set, timeout=20.0, what="the end of playback")
    late = Arrivals(probe, "/prediction", qos=LATCHED)
    ros.spin_until(lambda: len(late.items) >= 1, what="the latched message")
    assert late.texts == ["the prediction"]


def test_rosbag2_fixture_replays(ros: RosHarness, fixtures_dir: Path) -> None:
    got = Arrivals(ros.node("probe"), "/topic")
    player = make_player(ros, fixtures_dir / "talker", topics=["/topic"], rate=5.0)
    ros.spin_until(player.finished.is_set, timeout=20.0, what="the end of playback")
    ros.spin_until(lambda: len(got.items) >= 10, what="the talker's messages")
    assert got.texts == [f"Hello, world! {i}" for i in range(10)]


# --- the player as a process -------------------------------------------------------------


def _player(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    exe = Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim" / "player"
    return subprocess.run(
        [str(exe), "--ros-args", *args], capture_output=True, text=True, timeout=timeout
    )


def _truncated(tmp_path: Path) -> Path:
    bag = tmp_path / "cut"
    write_bag(bag, [("/chatter", T0 + i * MS, f"m{i}" * 50) for i in range(200)])
    mcap = bag / "cut_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    return bag


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing", "does not exist"),
        ("truncated", "trunc"),
        ("not_a_bag", ""),
        ("rate", "rate"),
    ],
)
def test_bad_bag_or_parameter_is_one_line_error(tmp_path: Path, case: str, expected: str) -> None:
    if case == "missing":
        args = ["-p", f"bag:={tmp_path / 'nope'}"]
    elif case == "truncated":
        args = ["-p", f"bag:={_truncated(tmp_path)}"]
    elif case == "not_a_bag":
        (tmp_path / "junk").mkdir()
        (tmp_path / "junk" / "metadata.yaml").write_text("not: [a bag\n")
        args = ["-p", f"bag:={tmp_path / 'junk'}"]
    else:
        write_bag(tmp_path / "ok", [("/chatter", T0, "m")])
        args = ["-p", f"bag:={tmp_path / 'ok'}", "-p", "rate:=0.0"]
    proc = _player(*args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and "ERROR" in errors[0], proc.stderr
    assert expected.lower() in errors[0].lower(), errors[0]


def test_process_plays_to_the_end_and_exits_0(tmp_path: Path) -> None:
    write_bag(tmp_path / "short", [("/chatter", T0 + i * 10 * MS, f"m{i}") for i in range(3)])
    proc = _player("-p", f"bag:={tmp_path / 'short'}")
    assert proc.returncode == 0, proc.stderr
    assert "played 3 messages" in proc.stdout + proc.stderr
