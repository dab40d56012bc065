"""The ``visualization`` markers of the dynamics and host nodes over ROS 2: published
at ``visualization.rate`` of the wall clock, none at rate 0, placed by
``visualization.position`` in ``visualization.frame``, and bad values refused at
start with a one-line error."""

from __future__ import annotations

import math
import subprocess
import time

import pytest
from nutation_msgs.msg import DamperState, SliderState
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_harness import Collector, RosHarness
from test_executables import executable
from visualization_msgs.msg import Marker, MarkerArray

from nutation_sim.errors import ParameterError
from nutation_sim.nodes._common import STATE_QOS, time_seconds
from nutation_sim.nodes.damper import DamperNode
from nutation_sim.nodes.dynamics import DynamicsNode
from nutation_sim.nodes.host import HostNode

pytestmark = pytest.mark.ros


def _overrides(values: dict[str, object]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _dynamics(ros: RosHarness, **values: object) -> DynamicsNode:
    return ros.add(DynamicsNode(context=ros.context, parameter_overrides=_overrides(values)))


def _by_ns(msg: MarkerArray) -> dict[str, Marker]:
    return {m.ns: m for m in msg.markers}


def test_markers_come_at_the_configured_wall_clock_rate(ros: RosHarness) -> None:
    # Half speed at 50 Hz output: the rate is the wall clock's, not the simulation's,
    # and the node leaves the executor idle most of the time even on a loaded machine.
    rate = 10.0
    node = _dynamics(
        ros,
        time_scale=0.5,
        publish_rate=50.0,
        **{
            "initial.r": 0.3,
            "visualization.rate": rate,
            "visualization.position": [2.0, 0.0, -1.0],
        },
    )
    probe = ros.node("probe")
    markers = Collector(ros, probe, MarkerArray, "visualization", 100)
    ros.wait_matched(markers.sub)
    markers.wait_for(2)
    first = len(markers.messages)
    start = time.monotonic()
    ros.spin_for(3.0)
    wall = time.monotonic() - start
    measured = (len(markers.messages) - first) / wall
    # A timer never runs early; a loaded 2-core machine (other node processes, the
    # probe on the same executor) may delay it.
    assert 0.5 * rate <= measured <= 1.1 * rate, measured
    assert node._markers.published >= len(markers.messages)
    periods = sorted(t.timer_period_ns for t in node.timers)
    assert round(1e9 / rate) in periods
    last = _by_ns(markers.messages[-1])
    assert set(last) == {"body", "rail", "slider", "trace", "momentum"}
    body, trace = last["body"], last["trace"]
    assert body.header.frame_id == "world" and body.type == Marker.CYLINDER
    assert (body.pose.position.x, body.pose.position.y, body.pose.position.z) == (2.0, 0.0, -1.0)
    # the shipped table: a = 0.15 m, L = 25 mm; the light at 2 a from the origin
    assert body.scale.z == pytest.approx(0.15) and last["rail"].scale.y == pytest.approx(0.05)
    assert trace.type == Marker.LINE_STRIP and len(trace.points) > 10
    for p in trace.points:
        r = math.dist((p.x, p.y, p.z), (2.0, 0.0, -1.0))
        assert r == pytest.approx(0.3, rel=1e-9)
    # coning (initial.r = 0.3 rad/s): the trace is a circle, not a point
    ys = [p.y for p in trace.points]
    assert max(ys) - min(ys) > 1e-3
    stamp = time_seconds(trace.header.stamp)
    assert all(time_seconds(m.header.stamp) == stamp for m in last.values())


def test_rate_zero_publishes_no_markers(ros: RosHarness) -> None:
    _dynamics(ros, time_scale=4.0, **{"visualization.rate": 0.0})
    probe = ros.node("probe")
    markers = Collector(ros, probe, MarkerArray, "visualization", 100)
    states = Collector(ros, probe, DamperState, "damper_state", 1000)
    ros.wait_matched(states.sub)
    states.wait_for(200)  # 2 s of simulation time, 0.5 s of wall time
    assert probe.count_publishers("/visualization") == 0
    assert markers.messages == []


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("visualization.position", [1.0, 2.0], "3 finite numbers"),
        ("visualization.frame", "", "frame id"),
    ],
)
def test_bad_values_are_refused_at_start(
    ros: RosHarness, name: str, value: object, reason: str
) -> None:
    with pytest.raises(ParameterError, match=reason):
        DynamicsNode(context=ros.context, parameter_overrides=_overrides({name: value}))


@pytest.mark.parametrize(
    "arg",
    ["visualization.rate:=-1.0", "visualization.position:=[0.0,1e9,0.0]"],
)
def test_bad_values_on_the_command_line_are_one_line_errors(arg: str) -> None:
    proc = subprocess.run(
        [str(executable("dynamics")), "--ros-args", "-p", arg],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert arg.split(":=")[0] in proc.stderr


def test_host_publishes_its_markers_with_the_dampers_slider(ros: RosHarness) -> None:
    host = ros.add(
        HostNode(
            context=ros.context,
            parameter_overrides=_overrides(
                {"duration": 1.5, "initial.r": 0.3, "visualization.rate": 50.0}
            ),
        )
    )
    ros.add(DamperNode(context=ros.context))
    probe = ros.node("probe")
    markers = Collector(ros, probe, MarkerArray, "visualization", 100)
    slider = Collector(ros, probe, SliderState, "slider_state", STATE_QOS)
    ros.wait_matched(markers.sub)
    ros.spin_until(lambda: host.lockstep.finished, timeout=300.0, what="the lockstep run")
    ros.spin_for(0.2)
    last = _by_ns(markers.messages[-1])
    # the hub, its rail and the slider where slider_state puts it; no momentum arrow
    assert set(last) == {"body", "rail", "slider", "trace"}
    # 1.5 s of 1 ms steps, thinned to one point per 5 ms (5 s / 1000 points)
    assert len(last["trace"].points) == 301
    y = slider.messages[-1].position
    ball = last["slider"].pose.position
    assert abs(y) > 1e-5
    assert math.dist((ball.x, ball.y, ball.z), (0.0, 0.0, 0.0)) == pytest.approx(
        math.hypot(0.15, y), rel=1e-9
    )


def test_exposure_and_a_new_arm_reshape_the_trace(ros: RosHarness) -> None:
    # clock_mode publish: stamps are simulation time
    values = {"initial.r": 0.3, "visualization.exposure": 1.0, "clock_mode": "publish"}
    _dynamics(ros, time_scale=4.0, **values)
    probe = ros.node("probe")
    markers = Collector(ros, probe, MarkerArray, "visualization", 100)
    ros.wait_matched(markers.sub)

    def newest_stamp() -> float:
        return time_seconds(markers.messages[-1].markers[0].header.stamp) if markers.messages else 0

    ros.spin_until(lambda: newest_stamp() > 1.2, what="markers after 1.2 s of simulation time")
    trace = _by_ns(markers.messages[-1])["trace"]
    assert len(trace.points) == 101  # 1 s of 10 ms steps, both ends included
    # a new slider arm a at run time: the table, the rail and the light (2 a) follow
    ros.call(
        probe.create_client(SetParameters, "/dynamics/set_parameters"),
        SetParameters.Request(
            parameters=[Parameter("slider.offset", value=0.2).to_parameter_msg()]
        ),
    )
    ros.spin_until(
        lambda: _by_ns(markers.messages[-1])["body"].scale.z == pytest.approx(0.2),
        what="markers of the new arm",
    )
    last = _by_ns(markers.messages[-1])
    assert last["rail"].pose.position.x == pytest.approx(0.2, abs=0.01)
    for p in last["trace"].points:
        assert math.dist((p.x, p.y, p.z), (0.0, 0.0, 0.0)) == pytest.approx(0.4, rel=1e-9)
