"""A fleet of spacecraft in one graph, on one clock, under the real ``ros2 launch``.

``fleet.launch.py`` and ``fleet.launch.xml`` start /sc1 .. /sc3 with the shipped
config/fleet.yaml (three different dampers) and record them into one bag, with
``clock:=internal`` (/sc1's dynamics owns /clock, the others follow it) and with
``clock:=external`` (this test is the host simulation that owns /clock). Checked:

* each vehicle's measured t_hat (``compare --namespace``) against its own prediction:
  from its gyro (``imu``, white noise of GYRO_NOISE added to the common parameters)
  inside the fit's 95 % interval, from its noise-free DamperState within 1e-4; the
  prediction is that of its own parameters (spin_table.yaml with its sections of
  fleet.yaml), three different ones;
* a torque sent to /sc2 acts on /sc2 only, and every vehicle's stamps run forward on
  the one clock (no vehicle sees another's time or a jump back);
* Ctrl-C (SIGINT to the process group, as a terminal sends it) ends every process
  cleanly, exit code 0, and the bag is complete with the count the recorder logged.

With ``effector:=true`` the hosts of a two-vehicle fleet run on /sc1's lockstep
clock; in-process tests check how a host follows an external clock.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import WrenchStamped
from nutation_msgs.msg import BodyMotion, DamperState, DecayEstimate
from rclpy.parameter import Parameter
from ros2_tools import TOOLS_ENV
from ros_harness import Collector, RosHarness
from rosgraph_msgs.msg import Clock

from nutation_sim.bag import BagReader, bag_info
from nutation_sim.config.paramfile import load_parameter_file, parameters_from_mapping
from nutation_sim.core import predict
from nutation_sim.core.schedule import ClockGate
from nutation_sim.nodes._common import STATE_QOS, time_msg, time_seconds
from nutation_sim.nodes.damper import DamperNode
from nutation_sim.nodes.host import HostNode
from nutation_sim.report.comparison import compare_bag
from nutation_sim.suite.telemetry import read_damper_states

pytestmark = pytest.mark.ros

SHARE = Path(get_package_share_directory("nutation_sim"))
VEHICLES = ("/sc1", "/sc2", "/sc3")
#: Each vehicle's record that is fitted [s after its first sample], about 1.5 damping
#: times of the slowest. Fixed, and the gyro noise seeded, so the fits are the same
#: from run to run (a vehicle's time starts at its first tick: its samples and their
#: noise do not depend on when that came).
FIT_END = 9.0
TIME_SCALE = 1.0
#: The torque sent to /sc2 only [N m], about the spin axis: it changes p by
#: TORQUE * hold / Ix = 2e-6 rad/s, too little to move t_hat out of the fit's interval
#: (100 times more moves it by 6e-4 relative: the tuned damper is sensitive to p).
TORQUE = (1e-5, 0.0, 0.0)
#: Processes of a dynamics fleet: a dynamics and an estimator per vehicle, one recorder.
FLEET_PROCESSES = sorted(["dynamics"] * 3 + ["estimator"] * 3 + ["recorder"])
#: Gyro white-noise density of every vehicle's imu [rad/s/sqrt(Hz)]: a measurement's
#: interval, where the noise-free DamperState's is as narrow as the fit's residual.
GYRO_NOISE = 2e-4


# ---------------------------------------------------------------------------------
# ros2 launch in a process group of its own


class Launch:
    """``ros2 launch nutation_sim ...`` as a terminal runs it; output collected."""

    def __init__(self, *arguments: str) -> None:
        self.proc = subprocess.Popen(
            ["ros2", "launch", "nutation_sim", *arguments],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=TOOLS_ENV,
            start_new_session=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def interrupt(self) -> int:
        """SIGINT to the group (Ctrl-C); the exit code of ros2 launch."""
        os.killpg(self.proc.pid, signal.SIGINT)
        code = self.proc.wait(timeout=60.0)
        self._reader.join(timeout=5.0)
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def _assert_clean_end(code: int, output: str, processes: list[str]) -> None:
    assert "Traceback" not in output, output
    assert "process has died" not in output, output
    finished = re.findall(r"\[(\w+)-\d+\]: process has finished cleanly", output)
    assert sorted(finished) == processes, output
    assert code == 0, output


def _assert_bag_complete(bag: Path, output: str) -> None:
    """Complete, with every message the recorder logged as received; nothing lost on
    a reliable topic (the best-effort imu may lose samples on a loaded machine: the
    middleware drops them, the recorder counts them)."""
    info = bag_info(bag, verify=True)
    assert info.bag_state == "complete" and not info.truncated and not info.losses
    logged = re.search(r"bag \S+: (\d+) of (\d+) received messages written, \d+ lost", output)
    assert logged is not None, output
    assert int(logged.group(1)) == int(logged.group(2)) == info.message_count > 0
    for line in re.findall(r"  (/sc\d+/\w+) \(([\w/]+)\): received .*", output):
        topic, type_name = line
        if type_name != "sensor_msgs/msg/Imu":
            assert re.search(
                rf"  {topic} \([\w/]+\): received \d+, written \d+, lost 0 ", output
            ), topic


# ---------------------------------------------------------------------------------
# What each vehicle should predict


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, inner in value.items():
            _flatten(f"{prefix}{key}.", inner, out)
    else:
        out[prefix[:-1]] = value


def expected_t_hat(namespace: str) -> float:
    """t_hat [s] of spin_table.yaml with the vehicle's sections of fleet.yaml."""
    mapping = load_parameter_file(SHARE / "config" / "spin_table.yaml", "dynamics")
    document = yaml.safe_load((SHARE / "config" / "fleet.yaml").read_text(encoding="utf-8"))
    for section in (f"{namespace}/*", f"{namespace}/dynamics"):
        if section in document:
            _flatten("", document[section]["ros__parameters"], mapping)
    params, model, initial = parameters_from_mapping(
        {k: v for k, v in mapping.items() if k != "seed"}
    )
    t_hat = predict(params, model=model, initial_r=initial.r).t_hat
    assert t_hat is not None
    return t_hat


def common_parameters(directory: Path) -> Path:
    """spin_table.yaml with gyro noise of GYRO_NOISE, as the launch's params:= file."""
    document = yaml.safe_load((SHARE / "config" / "spin_table.yaml").read_text(encoding="utf-8"))
    document["/**"]["ros__parameters"]["imu"] = {"gyro_noise_density": GYRO_NOISE}
    path = directory / "common.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def test_the_fleet_file_gives_three_different_vehicles() -> None:
    predicted = [expected_t_hat(ns) for ns in VEHICLES]
    assert len({round(t, 6) for t in predicted}) == 3, predicted


# ---------------------------------------------------------------------------------
# Driving the fleet from this process


def _spin_until(ros: RosHarness, condition: Callable[[], bool], timeout: float, what: str) -> None:
    ros.spin_until(condition, timeout=timeout, what=what)


def _send_torque(ros: RosHarness, probe: Any) -> None:
    """One torque message to /sc2, once /sc2's dynamics and the recorder listen."""
    pub = probe.create_publisher(WrenchStamped, "/sc2/external_torque", 10)
    _spin_until(ros, lambda: pub.get_subscription_count() >= 2, 90.0, "/sc2/external_torque")
    msg = WrenchStamped()
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = TORQUE
    pub.publish(msg)


class Progress:
    """The latest stamp [s] of each vehicle's damper_state, as this process hears it."""

    def __init__(self, probe: Any) -> None:
        self.first: dict[str, float] = {}
        self.latest = dict.fromkeys(VEHICLES, -1.0)
        for ns in VEHICLES:
            probe.create_subscription(
                DamperState, f"{ns}/damper_state", self._callback(ns), STATE_QOS
            )

    def _callback(self, ns: str) -> Callable[[DamperState], None]:
        def on_state(msg: DamperState) -> None:
            stamp = time_seconds(msg.header.stamp)
            self.first.setdefault(ns, stamp)
            self.latest[ns] = max(self.latest[ns], stamp)

        return on_state

    def recorded(self, span: float) -> bool:
        """Whether every vehicle has published ``span`` [s] of states."""
        return len(self.first) == len(VEHICLES) and all(
            self.latest[ns] - self.first[ns] >= span for ns in VEHICLES
        )


def _run_internal(ros: RosHarness) -> None:
    """Wait while /sc1 drives the fleet's clock and every vehicle follows it (a
    follower under load lags) for FIT_END and a second more, torque /sc2 on the way."""
    probe = ros.node("fleet_probe")
    progress = Progress(probe)
    _spin_until(ros, lambda: progress.recorded(0.5), 120.0, "every vehicle to start")
    _send_torque(ros, probe)
    _spin_until(ros, lambda: progress.recorded(FIT_END + 1.0), 180.0, "every vehicle's run")


def _run_external(ros: RosHarness) -> None:
    """Be the host simulation: /clock at 100 Hz of simulation time, paced on the wall
    clock at about TIME_SCALE, once every node of the fleet listens to it."""
    probe = ros.node("fleet_clock")
    progress = Progress(probe)
    # A history as deep as the followers' queue: a reliable writer drops the oldest
    # tick a slow reader has not taken yet when its history is full.
    pub = probe.create_publisher(Clock, "/clock", 1000)
    wanted = {(ns, name) for ns in VEHICLES for name in ("dynamics", "estimator")}
    wanted.add(("/", "recorder"))

    def listening() -> bool:
        infos = probe.get_subscriptions_info_by_topic("/clock")
        return wanted <= {(i.node_namespace, i.node_name) for i in infos}

    _spin_until(ros, listening, 120.0, "every node of the fleet on /clock")
    start = time.monotonic()
    torque_sent = False
    deadline = start + 300.0
    k = 0
    while not progress.recorded(FIT_END + 1.0):
        assert time.monotonic() < deadline, f"the fleet's run: {progress.latest}"
        t = k / 100.0
        pub.publish(Clock(clock=time_msg(t)))
        if progress.recorded(0.5) and not torque_sent:
            _send_torque(ros, probe)
            torque_sent = True
        ros.executor.spin_once(timeout_sec=0.0)
        # Paced at TIME_SCALE, and never more than 2 s ahead of the slowest vehicle.
        behind = t - min(progress.latest.values()) > 2.0
        delay = start + t / TIME_SCALE - time.monotonic()
        if behind or delay > 0:
            time.sleep(max(delay, 0.01))
            if behind:
                continue
        k += 1


# ---------------------------------------------------------------------------------
# What the bag must show


Row = tuple[float, tuple[float, float], float, float]


def _check_vehicles(bag: Path) -> dict[str, Row]:
    """Each vehicle's t_hat against its own prediction; returns the table: measured
    (imu) [s], its 95 % interval [s], predicted [s], relative error of the
    DamperState's t_hat [1]."""
    table = {}
    for ns in VEHICLES:
        truth = compare_bag(bag, namespace=ns, end=FIT_END)
        assert truth.topic == f"{ns}/damper_state"
        assert truth.parameters_source == "DecayPrediction message"
        error = truth.relative_error
        assert error is not None and abs(error) < 1e-4, (ns, error)
        gyro = compare_bag(bag, namespace=ns, topic="imu", end=FIT_END)
        assert gyro.topic == f"{ns}/imu"
        predicted = gyro.t_hat_analytic
        measured, interval = gyro.t_hat_measured, gyro.fit.t_hat_interval
        assert predicted is not None and measured is not None and interval is not None
        assert math.isclose(predicted, expected_t_hat(ns), rel_tol=1e-9), ns
        assert gyro.within_interval, (ns, measured, interval, predicted)
        upper = interval[1] if interval[1] is not None else math.inf
        table[ns] = (measured, (interval[0], upper), predicted, error)
    assert len({round(row[2], 6) for row in table.values()}) == 3
    return table


def _check_isolation_and_clock(bag: Path) -> None:
    active = DamperState.STATUS_TORQUE_ACTIVE
    for ns in VEHICLES:
        states = read_damper_states(bag, namespace=ns)
        assert states.duplicates == 0 and states.non_finite == 0
        torque = np.asarray(states.external_torque)
        status = np.asarray(states.status)
        if ns == "/sc2":
            on = np.any(torque != 0.0, axis=1)
            assert on.any() and np.allclose(torque[on], TORQUE)
            assert np.all((status[on] & active) != 0)
        else:
            assert not np.any(torque != 0.0) and not np.any(status & active), ns
    with BagReader(bag) as reader:
        for ns in VEHICLES:
            stamps = np.array(
                [
                    time_seconds(m.data.header.stamp)
                    for m in reader.messages([f"{ns}/damper_state"], raw=False)
                ]
            )
            # Forward only, in the order they came; every stamp a tick of the one
            # clock (100 Hz from 0: /sc1's output steps, or this test's ticks).
            assert np.all(np.diff(stamps) > 0.0), ns
            assert np.allclose(stamps * 100.0, np.round(stamps * 100.0), atol=1e-6), ns
            assert stamps[-1] - stamps[0] >= FIT_END, (ns, stamps[0], stamps[-1])
            reset = DecayEstimate.STATUS_RESET
            statuses = [m.data.status for m in reader.messages([f"{ns}/decay_estimate"], raw=False)]
            assert statuses and reset not in statuses, ns


@pytest.mark.slow
@pytest.mark.usefixtures("ros2_tools")
@pytest.mark.parametrize("clock", ["internal", "external"])
@pytest.mark.parametrize("launch_file", ["fleet.launch.py", "fleet.launch.xml"])
def test_a_fleet_of_three_under_ros2_launch(
    launch_file: str, clock: str, ros: RosHarness, tmp_path: Path
) -> None:
    assert (SHARE / "launch" / launch_file).is_file()
    bag = tmp_path / "fleet"
    launch = Launch(
        launch_file,
        "vehicles:=3",
        f"params:={common_parameters(tmp_path)}",
        f"clock:={clock}",
        "record:=true",
        f"bag:={bag}",
        f"time_scale:={TIME_SCALE:g}",
    )
    try:
        (_run_internal if clock == "internal" else _run_external)(ros)
        code = launch.interrupt()
    finally:
        launch.kill()
    _assert_clean_end(code, launch.output, FLEET_PROCESSES)
    _assert_bag_complete(bag, launch.output)
    table = _check_vehicles(bag)
    _check_isolation_and_clock(bag)
    for ns, (measured, (low, high), predicted, error) in table.items():
        print(
            f"{launch_file} {clock} {ns}: t_hat {measured:.4f} s [{low:.4f}, {high:.4f}] "
            f"predicted {predicted:.4f} s; DamperState {error:+.1e}"
        )


@pytest.mark.slow
@pytest.mark.usefixtures("ros2_tools")
def test_an_effector_fleet_runs_on_the_first_hosts_clock(tmp_path: Path) -> None:
    bag = tmp_path / "effector_fleet"
    launch = Launch(
        "fleet.launch.py",
        "vehicles:=2",
        "effector:=true",
        "duration:=4.0",
        "step:=0.002",
        "record:=true",
        f"bag:={bag}",
    )
    try:
        deadline = time.monotonic() + 400.0
        while launch.output.count("lockstep done at t = 4.000000 s") < 2:
            assert time.monotonic() < deadline and launch.proc.poll() is None, launch.output
            time.sleep(0.5)
        code = launch.interrupt()
    finally:
        launch.kill()
    processes = sorted(["host", "damper", "estimator"] * 2 + ["recorder"])
    _assert_clean_end(code, launch.output, processes)
    _assert_bag_complete(bag, launch.output)
    assert "/clock jumped back" not in launch.output
    for ns in VEHICLES[:2]:
        comparison = compare_bag(bag, namespace=ns)
        assert comparison.topic == f"{ns}/imu"
        error = comparison.relative_error
        assert error is not None and abs(error) < 0.01, (ns, error)
    # sc2's own damping (fleet.yaml's "/sc2/*" section) reached its host and damper.
    assert compare_bag(bag, namespace="/sc2").parameters.slider_damping == 3.0


# ---------------------------------------------------------------------------------
# A host that follows an external clock, in this process


def test_the_clock_gate_allows_up_to_the_latest_tick() -> None:
    gate = ClockGate()
    assert not gate.allows(0.0)
    assert not gate.tick(0.5)
    assert gate.allows(0.5) and gate.allows(0.5 + 5e-10) and not gate.allows(0.501)
    assert not gate.tick(0.4 + 0.1)  # the same tick again
    assert gate.tick(0.2)  # back: the clock's owner reset it
    assert gate.allows(0.2) and not gate.allows(0.3)


def _following_host(ros: RosHarness) -> HostNode:
    values = {"clock_mode": "external", "step": 0.01, "initial.r": 0.3}
    overrides = [Parameter(k, value=v) for k, v in values.items()]
    host = ros.add(
        HostNode(context=ros.context, namespace="/follow", parameter_overrides=overrides)
    )
    ros.add(DamperNode(context=ros.context, namespace="/follow"))
    return host


def test_a_host_steps_only_up_to_the_latest_tick(ros: RosHarness) -> None:
    host = _following_host(ros)
    probe = ros.node("tick_source")
    clock = probe.create_publisher(Clock, "/clock", 100)
    motion = Collector(ros, probe, BodyMotion, "/follow/body_motion", STATE_QOS)
    ros.wait_matched(motion.sub)
    _spin_until(ros, lambda: clock.get_subscription_count() >= 1, 45.0, "the host on /clock")
    # Without a tick, no step; the host publishes no /clock of its own.
    ros.spin_for(0.5)
    assert not host.lockstep.started and not motion.messages
    assert probe.count_publishers("/clock") == 1

    def stamps() -> list[float]:
        return [time_seconds(m.header.stamp) for m in motion.messages]

    def settle(last: float) -> None:
        _spin_until(
            ros, lambda: bool(motion.messages) and stamps()[-1] >= last - 1e-9, 45.0, f"t = {last}"
        )
        ros.spin_for(0.3)  # nothing may come beyond it

    clock.publish(Clock(clock=time_msg(0.05)))
    settle(0.05)
    assert np.allclose(stamps(), np.arange(6) * 0.01, atol=1e-9)  # exactly to the tick
    clock.publish(Clock(clock=time_msg(0.0755)))  # between grid points: up to 0.07
    settle(0.07)
    assert max(stamps()) == pytest.approx(0.07, abs=1e-9)
    clock.publish(Clock(clock=time_msg(0.02)))  # back: the plant starts over at 0
    _spin_until(ros, lambda: stamps()[-1] < 0.05, 45.0, "the host to start over")
    settle(0.02)
    after = stamps()[stamps().index(0.0, 1) :]
    assert np.allclose(after, [0.0, 0.01, 0.02], atol=1e-9)
    assert host.lockstep.counters.held_steps == 0
