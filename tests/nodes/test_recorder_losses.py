"""The recorder's honest counts and diagnostics through ROS: publication sequence
numbers per publisher (a start before the match not checked for a publisher already
there, counted as lost for one that appeared while recording), the summary's "not
checked", and the diagnostics it publishes while recording."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import Collector, RosHarness
from std_msgs.msg import String

from nutation_sim.bag import BagReader
from nutation_sim.bag.recording import ANONYMOUS
from nutation_sim.errors import ParameterError
from nutation_sim.nodes.recorder import RecorderNode

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def make_recorder(ros: RosHarness, output: Path, **params: Any) -> RecorderNode:
    overrides = [Parameter("output", value=str(output))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(RecorderNode(context=ros.context, parameter_overrides=overrides))


def _bag_count(bag: Path) -> int:
    with BagReader(bag) as reader:
        return sum(1 for _ in reader.records())


def test_sequence_numbers_count_a_missed_start_and_name_what_is_not_checked(
    ros: RosHarness, tmp_path: Path
) -> None:
    bag = tmp_path / "starts"
    probe = ros.node("probe")
    early = probe.create_publisher(String, "chatter", RELIABLE)
    for i in range(5):  # before any recorder exists: nobody can have them
        early.publish(String(data=f"before {i}"))
    rec = make_recorder(ros, bag, topics=["chatter"])
    ros.spin_until(lambda: "/chatter" in rec.recorded_topics, what="the recorder to subscribe")
    ros.wait_matched(early)
    for i in range(10):
        early.publish(String(data=f"early {i}"))
    stats = rec.stats["/chatter"]
    ros.spin_until(lambda: stats.received >= 10, what="the first publisher's messages")
    (first,) = stats.publishers.values()
    assert first.preexisting and (first.first, first.last, first.gaps) == (6, 15, 0)
    assert stats.unchecked_at_start == 5 and stats.lost == 0  # sent before the recorder existed
    if ANONYMOUS in stats.publishers:
        rec.close()
        pytest.skip("this rclpy gives no publisher gids: two publishers are told apart by gid")
    # A publisher in another participant appears while the topic is recorded and
    # publishes at once, before discovery has matched it with the recorder: what it
    # sends then is sent while recording and never arrives.
    other = Context()
    rclpy.init(context=other)
    late_node = Node("late", context=other)
    try:
        late = late_node.create_publisher(String, "/chatter", RELIABLE)
        for i in range(3):
            late.publish(String(data=f"unmatched {i}"))
        ros.spin_until(lambda: late.get_subscription_count() > 0, what="the late publisher's match")
        for i in range(10):
            late.publish(String(data=f"late {i}"))
        ros.spin_until(
            lambda: sorted(p.last for p in stats.publishers.values()) == [13, 15],
            what="the last message of each publisher",
        )
    finally:
        late_node.destroy_node()
        rclpy.try_shutdown(context=other)
    first, second = sorted(stats.publishers.values(), key=lambda p: not p.preexisting)
    assert first.preexisting and (first.first, first.last, first.gaps) == (6, 15, 0)
    assert not second.preexisting and second.last == 13 and second.gaps == 0
    from_late = 13 - second.before_first
    # Every message sent while recording is either in the bag or counted lost.
    assert stats.received == stats.written == 10 + from_late
    assert stats.lost == stats.lost_at_start == 13 - from_late
    assert stats.unchecked_at_start == 5  # sent before the recorder existed
    summary = rec.summary()
    assert "not checked: 5 sent before the first one received by publishers already" in summary
    assert f"lost {stats.lost} (sequence gaps 0, at the start {stats.lost}" in summary
    rec.close()
    assert _bag_count(bag) == stats.written


def _latest(collector: Collector, name: str) -> DiagnosticStatus | None:
    for msg in reversed(collector.messages):
        for status in msg.status:
            if status.name == name:
                return status
    return None


def test_diagnostics_are_published_while_recording(ros: RosHarness, tmp_path: Path) -> None:
    probe = ros.node("probe")
    diagnostics = Collector(ros, probe, DiagnosticArray, "/diagnostics", 100)
    pub = probe.create_publisher(String, "chatter", RELIABLE)
    rec = make_recorder(ros, tmp_path / "diag", topics=["chatter"], diagnostics_period=0.1)
    name = "/recorder: recording"
    ros.wait_matched(pub)
    ros.wait_matched(diagnostics.sub)
    for i in range(20):
        pub.publish(String(data=str(i)))

    def written(status: DiagnosticStatus | None) -> bool:
        return (
            status is not None
            and {v.key: v.value for v in status.values}.get("messages written") == "20"
        )

    ros.spin_until(lambda: written(_latest(diagnostics, name)), what="diagnostics counting 20")
    status = _latest(diagnostics, name)
    assert status is not None and status.level == DiagnosticStatus.OK
    assert status.message == "recording"
    values = {v.key: v.value for v in status.values}
    assert values["messages received"] == "20" and values["messages lost"] == "0"
    assert values["subscription queue depth [messages]"] == "1000"
    assert values["bag"] == str(tmp_path / "diag")
    for key in (
        "queue backlog, largest in the period [messages]",
        "write latency, largest in the period [s]",
        "write latency, mean in the period [s]",
        "longest chunk write in the period [s]",
    ):
        assert float(values[key]) >= 0.0, key
    # A queue more than half full shows as a warning before anything is lost.
    rec._recording.note_queue(900)
    lagging = rec.publish_diagnostics()
    assert lagging is not None and lagging.status[0].level == DiagnosticStatus.WARN
    assert lagging.status[0].message.startswith("lagging")
    rec.close()
    assert rec.publish_diagnostics() is None  # nothing once the bag is closed
    with pytest.raises((ParameterError, InvalidParameterValueException), match="diagnostics_per"):
        make_recorder(ros, tmp_path / "bad", diagnostics_period=-1.0)
