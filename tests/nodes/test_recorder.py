"""The recorder node: bit-exact recording through ROS, topic selection, QoS adaptation,
run info, sim time, write errors, and the process under SIGINT/SIGTERM/SIGKILL."""

from __future__ import annotations

import errno
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any, BinaryIO

import pytest
from ament_index_python.packages import get_package_prefix
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Vector3Stamped
from nutation_msgs.msg import DamperState
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from ros_harness import RosHarness
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from nutation_sim.bag import (
    BagExistsError,
    BagReader,
    BagWriter,
    read_run_info,
)
from nutation_sim.bag.writer import BAG_STATE_KEY
from nutation_sim.errors import ParameterError
from nutation_sim.nodes.dynamics import DynamicsNode
from nutation_sim.nodes.recorder import RecorderNode

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = ReliabilityPolicy.BEST_EFFORT


def make_recorder(
    ros: RosHarness, output: Path, namespace: str = "", **params: Any
) -> RecorderNode:
    overrides = [Parameter("output", value=str(output))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(
        RecorderNode(context=ros.context, namespace=namespace, parameter_overrides=overrides)
    )


def read_bag(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with BagReader(path) as reader:
        for rec in reader.records():
            out.setdefault(rec.topic, []).append(rec.data)
    return out


def decoded(bag: Path, topic: str = "/chatter", msg_type: Any = String) -> list[Any]:
    return [deserialize_message(d, msg_type) for d in read_bag(bag)[topic]]


def test_records_serialized_messages_bit_exact(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "exact"
    probe = ros.node("probe")
    pubs = {
        "/chatter": probe.create_publisher(String, "chatter", RELIABLE),
        "/vec": probe.create_publisher(Vector3Stamped, "vec", RELIABLE),
        "/state": probe.create_publisher(DamperState, "state", RELIABLE),
    }
    # What a bare raw subscription receives: the wire bytes. serialize_message() of the
    # same message can differ from them in CDR padding bytes, which it leaves unset.
    wire: dict[str, list[bytes]] = {name: [] for name in pubs}
    for name, pub in pubs.items():
        probe.create_subscription(pub.msg_type, name, wire[name].append, RELIABLE, raw=True)
    rec = make_recorder(ros, bag, topics=["chatter", "vec", "state"], chunk_size=4096)
    for pub in pubs.values():
        ros.spin_until(lambda p=pub: p.get_subscription_count() >= 2, what="two subscribers")
    sent: dict[str, list[Any]] = {name: [] for name in pubs}
    n = 60
    for i in range(n):
        msgs = {
            "/chatter": String(data=f"message {i} " + "x" * (i % 7)),
            "/vec": Vector3Stamped(),
            "/state": DamperState(),
        }
        msgs["/vec"].header.stamp = TimeMsg(sec=i, nanosec=17 * i)
        msgs["/vec"].vector.x, msgs["/vec"].vector.z = 0.1 * i, -1e-300 * i
        msgs["/state"].p, msgs["/state"].y, msgs["/state"].status = 3.0 + i, 1e-3 * i, i % 4
        for name, msg in msgs.items():
            pubs[name].publish(msg)
            sent[name].append(msg)
    ros.spin_until(
        lambda: rec.received_count >= 3 * n and sum(map(len, wire.values())) >= 3 * n,
        what="the recorder and the raw subscriber to receive all",
    )
    rec.close()
    rec.close()  # idempotent
    recorded = read_bag(bag)
    assert recorded == wire
    # A string has no interior padding: serialize_message() is the payload, up to the
    # zero padding to 4 bytes that a payload may carry on the wire.
    for data, msg in zip(recorded["/chatter"], sent["/chatter"], strict=True):
        plain = serialize_message(msg)
        assert data[: len(plain)] == plain and not data[len(plain) :].strip(b"\0")
    for name, msgs in sent.items():
        assert [deserialize_message(d, pubs[name].msg_type) for d in recorded[name]] == msgs
    with BagReader(bag) as reader:
        assert reader.custom_data[BAG_STATE_KEY] == "complete"
        counts = {t.name: t.message_count for t in reader.topics}
        types = {t.name: t.type for t in reader.topics}
        assert counts == {name: n for name in pubs}
        assert types["/state"] == "nutation_msgs/msg/DamperState"
        assert all(t.type_hash.startswith("RIHS01_") for t in reader.topics)
        records = list(reader.records())
        assert all(r.publish_time_ns > 0 for r in records)
        times = [r.log_time_ns for r in records]
        assert times == sorted(times)
    assert all(s.lost == 0 and s.written == n for s in rec.stats.values())
    # Third-party readers open it and decode with the stored schemas.
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        decoded = [
            reader.deserialize(raw, conn.msgtype)
            for conn, _, raw in reader.messages()
            if conn.topic == "/vec"
        ]
    assert [m.vector.x for m in decoded] == [0.1 * i for i in range(n)]


def test_latched_prediction_run_info_and_qos_adaptation(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "suite"
    # The dynamics node publishes decay_prediction (transient-local) once, before the
    # recorder exists: only a transient-local subscription gets it.
    dyn = ros.add(
        DynamicsNode(
            context=ros.context,
            namespace="sc1",
            parameter_overrides=[Parameter("time_scale", value=2.0)],
        )
    )
    rec = make_recorder(ros, bag, namespace="sc1", chunk_interval=0.2)
    ros.spin_until(
        lambda: (
            {"/sc1/decay_prediction", "/sc1/damper_state", "/sc1/imu"} <= set(rec.recorded_topics)
        ),
        what="the suite's topics to be recorded",
    )
    ros.spin_until(
        lambda: (
            rec.stats["/sc1/decay_prediction"].received >= 1
            and rec.stats["/sc1/damper_state"].received >= 20
            and rec.stats["/sc1/imu"].received >= 5
        ),
        what="suite messages",
    )
    assert dyn is not None
    rec.close()
    with BagReader(bag) as reader:
        topics = {t.name: t for t in reader.topics}
        pred = topics["/sc1/decay_prediction"]
        assert pred.message_count == 1
        assert pred.offered_qos_profiles[0].durability == "transient_local"
        assert topics["/sc1/imu"].offered_qos_profiles[0].reliability == "best_effort"
        run = read_run_info(reader)
        decoded = next(reader.messages("/sc1/decay_prediction", raw=False)).data
    assert rec.stats["/sc1/decay_prediction"].qos == "reliable/transient_local"
    assert rec.stats["/sc1/imu"].qos == "best_effort/volatile"
    assert run is not None
    assert run.parameters["slider.mass"] == pytest.approx(0.24)
    assert run.parameters["inertia.spin"] == pytest.approx(0.48)
    assert run.parameters["model"] == "paper" and run.parameters["mount"] == "pivot"
    assert run.prediction["t_hat"] == pytest.approx(decoded.t_hat)
    assert run.prediction["t_hat"] > 0


def test_regex_selection_discovers_topics_later(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "regex"
    rec = make_recorder(ros, bag, regex="^/a/", exclude_regex="skip$", discovery_period=0.05)
    probe = ros.node("probe")  # topics appear after the recorder started
    pubs = {
        name: probe.create_publisher(String, name, RELIABLE)
        for name in ("/a/one", "/a/two", "/a/skip", "/b/one")
    }
    ros.spin_until(lambda: {"/a/one", "/a/two"} <= set(rec.recorded_topics), what="regex discovery")
    for pub in (pubs["/a/one"], pubs["/a/two"]):
        ros.wait_matched(pub)
    for i in range(5):
        for pub in pubs.values():
            pub.publish(String(data=str(i)))
    ros.spin_until(lambda: rec.received_count >= 10, what="the regex topics")
    ros.spin_for(0.1)  # another discovery period: the others must still be left out
    rec.close()
    assert set(read_bag(bag)) == {"/a/one", "/a/two"}
    assert set(rec.recorded_topics) == {"/a/one", "/a/two"}


def test_qos_overrides_and_incompatible_publisher(ros: RosHarness, tmp_path: Path) -> None:
    overrides = tmp_path / "qos.yaml"
    overrides.write_text("/r:\n  reliability: best_effort\n  depth: 50\n")
    probe = ros.node("probe")
    pub_q = probe.create_publisher(String, "q", RELIABLE)
    pub_r = probe.create_publisher(String, "r", RELIABLE)
    rec = make_recorder(ros, tmp_path / "qos", topics=["q", "r"], qos_overrides=str(overrides))
    ros.spin_until(lambda: {"/q", "/r"} <= set(rec.recorded_topics), what="both topics")
    assert rec.stats["/q"].qos == "reliable/volatile"  # adapted to the publisher
    assert rec.stats["/r"].qos == "best_effort/volatile"  # as overridden
    # A best-effort publisher cannot serve the reliable subscription: reported.
    probe.create_publisher(String, "q", QoSProfile(depth=10, reliability=BEST_EFFORT))
    ros.spin_until(
        lambda: rec.stats["/q"].incompatible_publishers >= 1, what="the incompatible QoS event"
    )
    ros.wait_matched(pub_q)
    ros.wait_matched(pub_r)
    rec.close()
    overrides.write_text("/r:\n  reliability: sometimes\n")
    with pytest.raises(ParameterError, match="reliability"):
        make_recorder(ros, tmp_path / "qos2", qos_overrides=str(overrides))


def test_use_sim_time_log_times_follow_clock(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "simtime"
    probe = ros.node("probe")
    clock = probe.create_publisher(Clock, "/clock", 10)
    pub = probe.create_publisher(String, "chatter", RELIABLE)
    rec = make_recorder(ros, bag, topics=["chatter"], use_sim_time=True)
    ros.wait_matched(clock)
    ros.wait_matched(pub)
    t_ns = 1234 * 10**9 + 5678
    clock.publish(Clock(clock=TimeMsg(sec=1234, nanosec=5678)))
    ros.spin_until(lambda: rec.get_clock().now().nanoseconds == t_ns, what="sim time")
    for i in range(3):
        pub.publish(String(data=str(i)))
    ros.spin_until(lambda: rec.received_count >= 3, what="messages")
    rec.close()
    with BagReader(bag) as reader:
        assert [r.log_time_ns for r in reader.records()] == [t_ns] * 3


def test_existing_bag_is_refused_unless_overwrite(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "exists"
    with BagWriter(bag) as writer:
        writer.add_topic("/old", "std_msgs/msg/String")
    with pytest.raises(BagExistsError, match="already exists"):
        make_recorder(ros, bag)
    assert (bag / "exists_0.mcap").is_file()  # untouched
    rec = make_recorder(ros, bag, overwrite=True, topics=["chatter"])
    rec.close()
    with BagReader(bag) as reader:
        assert [t.name for t in reader.topics] == []
    with pytest.raises(ParameterError, match="output is required"):
        ros.add(RecorderNode(context=ros.context))
    with pytest.raises(ParameterError, match="regex"):
        make_recorder(ros, tmp_path / "bad_regex", regex="(")


class _FullDisk:
    """A file that takes ``budget`` bytes, then fails like a full disk."""

    def __init__(self, stream: BinaryIO, budget: int) -> None:
        self._stream, self._budget = stream, budget

    def write(self, data: bytes) -> int:
        if len(data) > self._budget:
            self._stream.write(data[: self._budget])
            self._budget = 0
            raise OSError(errno.ENOSPC, "No space left on device")
        self._budget -= len(data)
        return self._stream.write(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def test_disk_full_is_logged_counted_and_keeps_written_data(
    ros: RosHarness, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    original = BagWriter._open_output
    monkeypatch.setattr(
        BagWriter, "_open_output", lambda self, p: _FullDisk(original(self, p), 20_000)
    )
    bag = tmp_path / "full"
    probe = ros.node("probe")
    pub = probe.create_publisher(String, "chatter", RELIABLE)
    rec = make_recorder(ros, bag, topics=["chatter"], chunk_size=1024, compression="none")
    ros.wait_matched(pub)
    sent = [String(data=f"{i:06d}" * 20) for i in range(400)]
    for msg in sent:
        pub.publish(msg)
    ros.spin_until(lambda: rec.received_count >= len(sent), what="all messages")
    stats = rec.stats["/chatter"]
    assert stats.write_failed > 0 and stats.written < len(sent)
    kept = rec.flushed_message_count
    rec.close()  # does not raise
    assert "lost" in rec.summary()
    from nutation_sim.bag import recover_bag

    report = recover_bag(bag)
    assert report.messages_recovered == kept > 0
    assert read_bag(bag)["/chatter"] == [serialize_message(m) for m in sent[:kept]]


# --- the recorder as a process ---------------------------------------------------------


def _recorder_process(bag: Path) -> subprocess.Popen[str]:
    exe = Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim" / "recorder"
    return subprocess.Popen(
        [
            str(exe),
            "--ros-args",
            *("-p", f"output:={bag}", "-p", "topics:=[chatter]"),
            *("-p", "chunk_interval:=0.2", "-p", "chunk_size:=2048"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _live_count(bag: Path) -> int:
    """Messages readable now from a bag being written (complete chunks only)."""
    try:
        with BagReader(bag, tolerant=True) as reader:
            return sum(1 for _ in reader.records())
    except Exception:
        return 0


def _record_in_process(ros: RosHarness, bag: Path, n: int) -> tuple[Any, Any, list[Any]]:
    proc = _recorder_process(bag)
    probe = ros.node("probe")
    pub = probe.create_publisher(String, "chatter", RELIABLE)
    ros.wait_matched(pub, timeout=30.0)
    sent = []
    for i in range(n):
        msg = String(data=f"process message {i}")
        pub.publish(msg)
        sent.append(msg)
    # Within chunk_interval everything the recorder got is on disk.
    ros.spin_until(lambda: _live_count(bag) >= n, timeout=20.0, what="the chunks on disk")
    return proc, pub, sent


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_process_closes_bag_on_signal(ros: RosHarness, tmp_path: Path, sig: int) -> None:
    bag = tmp_path / "signal"
    proc, _, sent = _record_in_process(ros, bag, 200)
    try:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    with BagReader(bag) as reader:  # strict: a complete bag
        assert reader.custom_data[BAG_STATE_KEY] == "complete"
        assert not reader.truncated
    assert set(read_bag(bag)) == {"/chatter"}
    assert decoded(bag) == sent


def test_recorder_process_sigkill_is_recoverable(ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    proc, pub, sent = _record_in_process(ros, bag, 200)
    try:
        for i in range(50):  # in the chunk being filled when the kill comes
            msg = String(data=f"late message {i}")
            pub.publish(msg)
            sent.append(msg)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    cli = [sys.executable, "-m", "nutation_sim", "bag"]
    info = subprocess.run([*cli, "info", str(bag)], capture_output=True, text=True, timeout=60)
    assert info.returncode != 0 and "TRUNCATED" in info.stdout, info.stdout + info.stderr
    done = subprocess.run([*cli, "recover", str(bag)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    got = decoded(bag)  # strict reader: the bag is valid again
    assert len(got) >= 200
    assert got == sent[: len(got)]
