"""The running nodes' parameters and services through the real ``ros2 param`` and
``ros2 service call``.

One ``ros2 launch nutation_sim suite.launch.py`` (dynamics, estimator, recorder) and
one ``ros2 run nutation_sim player`` serve every parameter test and their services;
``ros2 run`` of the ``damper`` and a host (``host``; ``basilisk_host`` when Basilisk is
importable) serves the co-simulation's services. ``ros2 param`` goes through a
``ros2`` daemon of this test domain, started for the module and stopped after it.

For each node: ``describe`` gives the description with its unit, the range and
read-only; ``get`` gives the value the node was started with; ``set`` of a bad value
(out of range, NaN, the wrong type, a read-only parameter) is refused with its
reason and ``get`` afterwards gives the old value; ``set`` of a good value is applied
(``get`` gives it). Every service the nodes create is called: success, and the
refusal where the service has one. The ``ros2`` processes of one step run at once
(each takes seconds on a loaded 2-core machine); the steps of a node run in order.
Where the bundled ``ros2 service call`` cannot run (Jazzy's rclpy, see
:data:`SERVICE_CALL_UNAVAILABLE`) the service tests skip with that reason.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import rclpy
from ros2_tools import (
    READY,
    REPO,
    Ros2Process,
    finished_cleanly,
    process_ready,
    ros2,
    ros2_daemon,
    started_processes,
    wait_for_nodes,
)

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.shipped import shipped_config
from nutation_sim.core import predict

sys.path.insert(0, str(REPO / "tests" / "cosim"))
from basilisk_support import require_basilisk  # beside the Basilisk tests

pytestmark = pytest.mark.slow
NS = "/ros2_param"
#: The bundle's ros2service (ros2cli's rolling branch) runs ``with rclpy.init():``,
#: which needs the init context manager of Kilted's rclpy; Jazzy's ``rclpy.init``
#: returns None, so ``ros2 service call`` ends in a TypeError there, before any call.
SERVICE_CALL_UNAVAILABLE = (
    None
    if hasattr(rclpy, "InitContextManager")
    else "the bundled ros2service needs rclpy.init() as a context manager, which this "
    "distro's rclpy (Jazzy) lacks: `ros2 service call` cannot run here"
)
needs_service_call = pytest.mark.skipif(
    SERVICE_CALL_UNAVAILABLE is not None, reason=str(SERVICE_CALL_UNAVAILABLE)
)


@dataclass(frozen=True)
class ParamCase:
    """What one node's parameters must do under ``ros2 param``."""

    node: str
    name: str  # a parameter tested through get, describe and set
    unit: str  # in its description
    low: str  # its range as describe prints it
    high: str
    good: str | None  # a value set must apply (None: read-only)
    bad: tuple[tuple[str, str], ...]  # (value, the reason set must give)
    read_only: str  # a read-only parameter of the node
    read_only_try: str  # a value to try on it


OUT_OF_RANGE = "out of range"
WRONG_TYPE = "Wrong parameter type"
READ_ONLY = "read-only parameter"
PARAMS = (
    ParamCase(
        "dynamics",
        "slider.damping",
        "[N s/m]",
        "0.0",
        "1000000000000.0",
        "30.0",
        (("-1.0", OUT_OF_RANGE), (".nan", OUT_OF_RANGE), ("abc", WRONG_TYPE)),
        "spin_rate",
        "10.0",
    ),
    ParamCase(
        "estimator",
        "converge_rel_std",
        "[1]",
        "1e-06",
        "10.0",
        "0.2",
        (("20.0", OUT_OF_RANGE), (".nan", OUT_OF_RANGE)),
        "input",
        "imu",
    ),
    ParamCase(
        "player",
        "rate",
        "[1]",
        "1e-06",
        "1000000.0",
        "2.0",
        (("0.0", OUT_OF_RANGE), ("fast", WRONG_TYPE)),
        "loop",
        "false",
    ),
    ParamCase(
        "recorder",
        "queue_depth",
        "[messages]",
        "1",
        "1000000",
        None,  # every recorder parameter fixes the bag: all read-only
        (("10", READ_ONLY),),
        "output",
        "elsewhere",
    ),
)


#: What the fixture starts a node with beyond its declared defaults.
STARTED_WITH: dict[str, dict[str, Any]] = {"player": {"loop": True}}


def _defaults(node: str) -> dict[str, Any]:
    """The node's declared defaults (what it runs with: the launch gives these)."""
    module = __import__(f"nutation_sim.nodes.{node}", fromlist=["PARAMETERS"])
    return {p.name: p.default for p in module.PARAMETERS}


@dataclass
class Graph:
    env: dict[str, str]
    bag: Path


def _all_up(output: str) -> bool:
    labels = started_processes(output)
    return len(labels) == 3 and all(process_ready(output, label) for label in labels)


@pytest.fixture(scope="module")
def daemon() -> Iterator[dict[str, str]]:
    with ros2_daemon() as env:
        yield env


@pytest.fixture(scope="module")
def graph(
    daemon: dict[str, str],
    fixtures_dir: Path,
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[Graph]:
    """The suite launched in NS (recording) and a player beside it, all up and seen
    by the daemon; ended by Ctrl-C, cleanly."""
    env = daemon
    bag = tmp_path_factory.mktemp("ros2_param") / "bag"
    launch_argv = ["ros2", "launch", "nutation_sim", "suite.launch.py", f"namespace:={NS}"]
    launch_argv += ["record:=true", f"bag:={bag}"]
    player_argv = ["ros2", "run", "nutation_sim", "player", "--ros-args", "-r", f"__ns:={NS}"]
    player_argv += ["-p", f"bag:={fixtures_dir / 'talker'}", "-p", "loop:=true"]
    player_argv += ["-p", "topics:=[/topic]", "-p", f"remap:=['/topic:={NS}/topic']"]
    with Ros2Process(launch_argv, env) as launch:
        assert launch.wait_for(_all_up, 120.0), launch.output
        with Ros2Process(player_argv, env) as player:
            assert player.wait_for(lambda out: "playing " in out, 120.0), player.output
            wait_for_nodes(env, [f"{NS}/{case.node}" for case in PARAMS])
            yield Graph(env, bag)
            assert player.interrupt() == 0, player.output
        code = launch.interrupt()
        assert "Traceback" not in launch.output + player.output
        assert finished_cleanly(launch.output) == ["dynamics", "estimator", "recorder"]
        assert code == 0, launch.output


def _param(env: dict[str, str], *args: str) -> tuple[str, str]:
    """``ros2 param ARGS...``: (stdout, stderr); it must exit 0 without a traceback
    (a refused set exits 0 too, with the reason on stderr)."""
    done = ros2(env, "param", *args, timeout=90.0)
    assert done.returncode == 0, f"ros2 param {args}: {done.stdout}{done.stderr}"
    assert "Traceback" not in done.stderr, done.stderr
    return done.stdout, done.stderr


def _value(text: str) -> Any:
    """The value of a ``ros2 param get`` answer ("Double value is: 4.97")."""
    kind, shown = text.strip().split(" value is: ", 1)
    if kind in ("Double", "Integer"):
        return float(shown)
    if kind == "Boolean":
        return shown == "True"
    return shown


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, float(b), rel_tol=1e-12)
    return bool(a == b)


def _check_described(case: ParamCase, shown: str) -> None:
    blocks = {b.split("\n", 1)[0]: b for b in shown.split("Parameter name: ")[1:]}
    block = blocks[case.name]
    assert case.unit in block.split("Description: ", 1)[1].split("\n", 1)[0], block
    assert f"Min value: {case.low}" in block and f"Max value: {case.high}" in block, block
    assert ("Read only: true" in block) == (case.good is None), block
    assert "Read only: true" in blocks[case.read_only], blocks[case.read_only]


def _all(jobs: list[Callable[[], Any]]) -> list[Any]:
    with ThreadPoolExecutor(max_workers=max(1, len(jobs))) as pool:
        return list(pool.map(lambda job: job(), jobs))


def _exercise(case: ParamCase, graph: Graph) -> str:
    """describe; the bad sets at once; get of both parameters (the values the node
    was started with: kept); the good set; get. Returns a summary line."""
    env, node = graph.env, f"{NS}/{case.node}"
    given = {**_defaults(case.node), **STARTED_WITH.get(case.node, {})}
    if case.node == "recorder":
        given["output"] = str(graph.bag)
    shown, _ = _param(env, "describe", node, case.name, case.read_only)
    _check_described(case, shown)

    def get(name: str) -> Any:
        return _value(_param(env, "get", node, name)[0])

    tries = [(case.name, value, reason) for value, reason in case.bad]
    tries.append((case.read_only, case.read_only_try, READ_ONLY))
    answers = _all([(lambda n=n, v=v: _param(env, "set", node, n, v)) for n, v, _ in tries])
    for (name, value, reason), (out, err) in zip(tries, answers, strict=True):
        assert "Setting parameter failed" in err and reason in err, (name, value, out, err)
    kept = _all([lambda: get(case.name), lambda: get(case.read_only)])
    assert _same(kept[0], given[case.name]), (case.name, kept, given[case.name])
    assert _same(kept[1], given[case.read_only]), (case.read_only, kept, given[case.read_only])
    if case.good is not None:
        out, err = _param(env, "set", node, case.name, case.good)
        assert "Set parameter successful" in out, out + err
        assert _same(get(case.name), float(case.good))
    applied = f"{case.name} := {case.good} applied" if case.good else "all read-only"
    return f"{case.node}: {len(tries)} bad sets refused, the old values kept; {applied}"


def test_ros2_param_get_set_describe_on_every_node(graph: Graph) -> None:
    summaries = _all([(lambda case=case: _exercise(case, graph)) for case in PARAMS])
    print("\n".join(summaries))


# --------------------------------------------------------------------------- services
_RESPONSE = re.compile(r"success=(True|False), message=(?:'([^']*)'|\"([^\"]*)\")")


def _call(env: dict[str, str], service: str, kind: str, request: str = "{}") -> tuple[bool, str]:
    """``ros2 service call``: (success, message) of the response."""
    done = ros2(env, "service", "call", service, kind, request, timeout=90.0)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stdout + done.stderr
    response = done.stdout.split("response:", 1)[1]
    match = _RESPONSE.search(response)
    assert match, done.stdout
    return match.group(1) == "True", match.group(2) or match.group(3) or ""


def _field(env: dict[str, str], service: str, kind: str, request: str, name: str) -> float:
    """One float field of the response (``t_hat=5.1``), after a successful call."""
    done = ros2(env, "service", "call", service, kind, request, timeout=90.0)
    assert "success=True" in done.stdout, done.stdout + done.stderr
    match = re.search(rf"\b{name}=([-+0-9.e]+)", done.stdout.split("response:", 1)[1])
    assert match, done.stdout
    return float(match.group(1))


IMPULSE = "nutation_msgs/srv/ApplyImpulse"
TRIGGER = "std_srvs/srv/Trigger"


def _spin_table_request(**changes: float) -> str:
    """A PredictDecay request for the shipped spin table (SI units), ``changes`` applied."""
    params, _, _ = load_parameters(shipped_config())
    fields = {
        "inertia_spin": params.inertia_spin,
        "inertia_transverse": params.inertia_transverse,
        "inertia_transverse_z": params.inertia_transverse,
        "slider_mass": params.slider_mass,
        "slider_offset": params.slider_offset,
        "slider_stiffness": params.slider_stiffness,
        "slider_damping": params.slider_damping,
        "slider_travel": params.slider_travel,
        "spin_rate": params.spin_rate,
        **changes,
    }
    inner = ", ".join(f"{k}: {v!r}" for k, v in fields.items())
    return f"{{parameters: {{{inner}, mount: 0}}, model: 0, initial_r: 0.0}}"


@needs_service_call
def test_ros2_service_call_on_the_dynamics_and_the_player(graph: Graph) -> None:
    env = graph.env
    params, _, _ = load_parameters(shipped_config())
    expected = predict(params, model="paper").t_hat
    assert expected is not None and math.isfinite(expected)
    small, large = "{impulse: {x: 0.0, y: 0.01, z: 0.0}}", "{impulse: {x: 0.0, y: 5000.0, z: 0.0}}"
    jobs: list[Callable[[], Any]] = [
        lambda: _call(env, f"{NS}/apply_impulse", IMPULSE, small),
        lambda: _call(env, f"{NS}/apply_impulse", IMPULSE, large),
        lambda: _call(env, f"{NS}/apply_impulse", IMPULSE, "{impulse: {x: .nan}}"),
        lambda: _call(env, f"{NS}/reset", TRIGGER),
        lambda: _field(
            env, f"{NS}/predict_decay", "nutation_msgs/srv/PredictDecay",
            _spin_table_request(), "t_hat",
        ),
        lambda: _call(
            env, f"{NS}/predict_decay", "nutation_msgs/srv/PredictDecay",
            _spin_table_request(slider_mass=-1.0),
        ),
        lambda: _player_services(env),
    ]  # fmt: skip
    applied, too_large, not_finite, reset, t_hat, refused, player = _all(jobs)
    assert applied[0], applied
    assert too_large == (False, "impulse magnitude exceeds max_impulse = 1000 N m s")
    assert not_finite == (False, "impulse must be finite")
    assert reset == (True, "reset to the initial state at t = 0")
    assert t_hat == pytest.approx(expected, rel=1e-9)
    assert not refused[0] and "slider" in refused[1].lower(), refused
    print(f"dynamics: 3 services, 6 calls (3 refused as they must); player: {player}")


def _player_services(env: dict[str, str]) -> str:
    """toggle_paused (it pauses), pause (already paused), resume, get_status: in order."""

    def call(name: str) -> tuple[bool, str]:
        return _call(env, f"{NS}/{name}", TRIGGER)

    toggled, again, resumed, status = (
        call(name) for name in ("toggle_paused", "pause", "resume", "get_status")
    )
    assert toggled[0] and toggled[1].startswith("paused at "), toggled
    assert again[0] and again[1].startswith("already paused "), again
    assert resumed[0] and resumed[1].startswith("resumed "), resumed
    assert status[0] and status[1].startswith("playing at "), status
    return f"4 services, 4 calls; status {status[1]!r}"


@needs_service_call
@pytest.mark.parametrize("host", ["host", "basilisk_host"])
def test_ros2_service_call_on_the_cosimulation_nodes(host: str, daemon: dict[str, str]) -> None:
    # Each in a namespace of its own: the host waits for its damper and the damper
    # for body motion, so neither takes the two cores for a lockstep while the ros2
    # processes run; the services answer the same either way.
    if host == "basilisk_host":
        require_basilisk()
    env = daemon
    ns = {name: f"{NS}_{host}_{name}" for name in ("damper", host)}
    runs = [
        Ros2Process(
            ["ros2", "run", "nutation_sim", name, "--ros-args", "-r", f"__ns:={ns[name]}"], env
        )
        for name in ns
    ]
    try:
        for run, name in zip(runs, ns, strict=True):
            assert run.wait_for(lambda out, name=name: READY[name] in out, 120.0), run.output
        slider, damper, body = "nutation_msgs/srv/ApplySliderImpulse", ns["damper"], ns[host]
        jobs: list[Callable[[], tuple[bool, str]]] = [
            lambda: _call(env, f"{damper}/apply_slider_impulse", slider, "{impulse: 0.001}"),
            lambda: _call(env, f"{damper}/apply_slider_impulse", slider, "{impulse: 100.0}"),
            lambda: _call(env, f"{damper}/apply_slider_impulse", slider, "{impulse: .nan}"),
            lambda: _call(env, f"{body}/apply_impulse", IMPULSE, "{impulse: {y: 0.01}}"),
            lambda: _call(env, f"{body}/apply_impulse", IMPULSE, "{impulse: {y: 5000.0}}"),
            lambda: _call(env, f"{body}/reset", TRIGGER),
        ]
        kick, kick_large, kick_nan, impulse, impulse_large, reset = _all(jobs)
        ended = [(run.interrupt(), run.output) for run in runs]
    finally:
        for run in runs:
            run.kill()
    assert kick[0], kick
    assert kick_large == (False, "slider impulse magnitude exceeds max_impulse = 10 N s")
    assert kick_nan == (False, "impulse and time must be finite")
    assert impulse[0], impulse
    assert impulse_large == (False, "impulse magnitude exceeds max_impulse = 1000 N m s")
    assert reset[0], reset
    for code, output in ended:
        assert code == 0 and "Traceback" not in output, output
    print(f"damper and {host}: 3 services, 6 calls (3 refused as they must)")
