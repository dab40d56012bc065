"""The README's main job (``make demo``): the suite on the paper's spin-table test.

1. starts the ``recorder`` and the ``estimator`` as separate processes, then the
   ``dynamics`` node publishing /clock, accelerated (``--time-scale``);
2. once every node sees the others (waiting on the ROS graph, not on a timer) it
   resets the dynamics to t = 0 and, like the paper's test, applies an angular
   impulse at t = 1 s that starts the coning;
3. runs to ``--duration`` seconds of simulation time, then stops the nodes with
   SIGINT (the recorder closes its bag cleanly);
4. compares the bag with the analytic prediction (as ``nutation-sim compare`` does)
   and writes the report, its JSON and the figures to ``--out``.

    nutation-sim demo --out out/demo
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.shipped import installed_paths, shipped_config
from nutation_sim.errors import ParameterError
from nutation_sim.orchestration.processes import GraphSession, OrchestrationError

#: The demo's flight-like gyro besides its white noise (--gyro-noise-density): a MEMS
#: rate gyro of the Analog Devices ADXRS453 class. From its data sheet (Rev. B, first
#: page): bias stability 16 deg/h, here the Allan floor of a Gauss-Markov bias (sigma =
#: floor / 0.618, correlation time 100 s assumed), and its +-300 deg/s range (left out:
#: the spin table's spin rate is above it). The turn-on bias (within +-0.4 deg/s) and
#: the LSB of 1/80 deg/s are typical of the class, not verified against the data sheet.
DEMO_GYRO = {
    "imu.bias_instability": 1.26e-4,  # [rad/s]
    "imu.bias_correlation_time": 100.0,  # [s]
    "imu.gyro_bias.y": 5.0e-3,  # [rad/s]
    "imu.gyro_bias.z": -4.0e-3,  # [rad/s]
    "imu.quantization": 2.18e-4,  # [rad/s]
}


@dataclass(frozen=True)
class DemoSettings:
    """What one demo run does (units in brackets)."""

    params_file: Path
    bag: Path
    log_dir: Path
    duration: float  # simulated time [s]
    impulse_time: float  # when the impulse lands [s]
    initial_r: float  # r just after the impulse [rad/s]
    time_scale: float  # simulated s per wall s [1]
    publish_rate: float  # output rate [Hz]
    gyro_noise_density: float  # white noise of the imu topic [rad/s/sqrt(Hz)]
    timeout: float  # discovery and service timeout [s]


def _dynamics_argv(lib: Path, settings: DemoSettings) -> list[str]:
    overrides = {
        "clock_mode": "publish",
        "time_scale": repr(settings.time_scale),
        "publish_rate": repr(settings.publish_rate),
        "initial.r": "0.0",
        "paused": "true",
        # The demo, the estimator and the recorder: time starts only once the
        # dynamics' publisher has matched all three.
        "wait_for_subscribers": "3",
        "imu.gyro_noise_density": repr(settings.gyro_noise_density),
        **{name: repr(value) for name, value in DEMO_GYRO.items()},
    }
    argv = [str(lib / "dynamics"), "--ros-args", "--params-file", str(settings.params_file)]
    for name, value in overrides.items():
        argv += ["-p", f"{name}:={value}"]
    return argv


def _start_nodes(session: GraphSession, settings: DemoSettings) -> None:
    """Recorder and estimator first, then the (paused) dynamics; returns once all
    three and the demo's own node are subscribed to damper_state."""
    _, lib = installed_paths()
    common = ["--ros-args", "--params-file", str(settings.params_file), "-p", "use_sim_time:=true"]
    session.start("recorder", [str(lib / "recorder"), *common, "-p", f"output:={settings.bag}"])
    session.start("estimator", [str(lib / "estimator"), *common])
    node = session.node
    session.spin_until(
        "the estimator to subscribe to damper_state",
        lambda: node.count_subscribers("damper_state") >= 2,
        settings.timeout,
    )
    session.start("dynamics", _dynamics_argv(lib, settings))
    # The recorder subscribes once it sees a publisher (it learns the type from the
    # graph, as rosbag2 does); when everyone listens, time starts at t = 0 and the
    # bag holds the whole run.
    session.spin_until(
        "the recorder to subscribe to damper_state",
        lambda: node.count_subscribers("damper_state") >= 3,
        settings.timeout,
    )


def _start_run(session: GraphSession, settings: DemoSettings, impulse_z: float) -> None:
    """Reset to t = 0, schedule the impulse at ``impulse_time``, unpause."""
    from nutation_msgs.srv import ApplyImpulse
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    node, limit = session.node, settings.timeout
    session.call(node.create_client(Trigger, "reset"), Trigger.Request(), limit)
    # Like the paper's test: the impulse lands at exactly t = impulse_time.
    request = ApplyImpulse.Request()
    request.impulse.z = impulse_z
    request.time = settings.impulse_time
    reply = session.call(node.create_client(ApplyImpulse, "apply_impulse"), request, limit)
    if not reply.success:
        raise OrchestrationError(f"the impulse was refused: {reply.message}")
    # (Jazzy's rclpy leaves Parameter unannotated; Kilted's annotates it.)
    paused = Parameter("paused", value=False).to_parameter_msg()  # type: ignore[no-untyped-call, unused-ignore]
    unpause = SetParameters.Request(parameters=[paused])
    client = node.create_client(SetParameters, "dynamics/set_parameters")
    result = session.call(client, unpause, limit).results[0]
    if not result.successful:
        raise OrchestrationError(f"could not start the dynamics: {result.reason}")


def _estimate_summary(est: Any) -> dict[str, Any] | None:
    """The online estimator's last DecayEstimate as JSON-ready values (SI)."""
    if est is None:
        return None
    return {
        "status": int(est.status),
        "method": est.method,
        "alpha": est.alpha,
        "alpha_std": est.alpha_std,
        "t_hat": est.t_hat if est.has_t_hat else None,
        "t_hat_interval": [est.t_hat_lower, est.t_hat_upper if est.t_hat_upper_bounded else None],
        "t_hat_predicted": est.t_hat_predicted if est.has_prediction else None,
        "relative_error": est.relative_error if est.has_prediction else None,
        "samples": est.samples,
        "converged": bool(est.converged),
    }


def _stamp(msg: Any) -> float:
    """A message's header stamp [s]; -inf for None."""
    if msg is None:
        return -math.inf
    return float(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)


def run_suite(settings: DemoSettings) -> dict[str, Any]:
    """Run dynamics, estimator and recorder; return what the demo saw over ROS.

    Raises:
        OrchestrationError: a node died, a wait timed out, or a node exited non-zero.
    """
    from nutation_msgs.msg import DamperState, DecayEstimate

    params, _, _ = load_parameters(settings.params_file, "dynamics")
    impulse_z = params.inertia_transverse * settings.initial_r  # [N m s]: r jumps by initial_r
    seen: dict[str, Any] = {"t": 0.0, "estimate": None, "states": 0}

    def on_state(msg: Any) -> None:
        seen["t"] = _stamp(msg)
        seen["states"] += 1

    def on_estimate(msg: Any) -> None:
        seen["estimate"] = msg

    with GraphSession("demo", settings.log_dir) as session:
        session.node.create_subscription(DamperState, "damper_state", on_state, 100)
        session.node.create_subscription(DecayEstimate, "decay_estimate", on_estimate, 10)
        try:
            _start_nodes(session, settings)
            _start_run(session, settings, impulse_z)
            scale = settings.time_scale
            wall = settings.duration / scale if scale > 0 else settings.duration
            session.spin_until(
                f"t = {settings.duration} s",
                lambda: seen["t"] >= settings.duration,
                settings.timeout + 2 * wall,
            )
            # The estimator stamps an estimate with its last sample's time: wait for
            # one that has seen the whole run (under load it may lag the dynamics).
            session.spin_until(
                f"a decay_estimate of the samples up to t = {settings.duration} s",
                lambda: _stamp(seen["estimate"]) >= settings.duration,
                settings.timeout,
            )
        finally:
            # The dynamics first (no new data), then the recorder closes its bag.
            codes = session.stop_all(order=("dynamics", "estimator"))
    bad = {k: v for k, v in codes.items() if v != 0}
    if bad:
        raise OrchestrationError(f"nodes exited with errors {bad}; logs in {settings.log_dir}")
    return {
        "impulse": {
            "time": settings.impulse_time,
            "angular_impulse_z": impulse_z,
            "initial_r": settings.initial_r,
        },
        "states_seen": seen["states"],
        "online_estimate": _estimate_summary(seen["estimate"]),
        "exit_codes": codes,
    }


def _check_arguments(args: argparse.Namespace) -> None:
    """Raise ParameterError for a non-positive or non-finite option, or an impulse
    at or after the end."""
    for name in ("duration", "impulse_time", "initial_r", "time_scale", "rate", "timeout"):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0:
            raise ParameterError(
                f"--{name.replace('_', '-')} must be a positive number, got {value}"
            )
    if args.impulse_time >= args.duration:
        raise ParameterError("--impulse-time must be before the end of --duration")


def _interval_text(lo: float, hi: float | None) -> str:
    return f"95 % [{lo:.3f}, {hi if hi is not None else math.inf:.3f}] s"


def _bias_text(bias_q: float | None, bias_r: float | None) -> str:
    if bias_q is None or bias_r is None:
        return ""
    return f", fitted gyro bias q {bias_q:+.2e}, r {bias_r:+.2e} rad/s"


def _compare(bag: Path, report: Path, figures_dir: Path, json_out: Path) -> None:
    """What ``nutation-sim compare BAG --plot DIR --report FILE --json-out FILE`` writes
    and prints: the figures, the Markdown report, the JSON object and the text table."""
    from nutation_sim.report.comparison import compare_bag
    from nutation_sim.report.markdown import format_comparison, write_markdown
    from nutation_sim.report.plots import plot_comparison

    comparison = compare_bag(bag)
    figures = plot_comparison(comparison, figures_dir)
    write_markdown(comparison, report, figures)
    summary = comparison.to_dict()
    summary["figures"] = [str(f) for f in figures]
    summary["report"] = str(report)
    json_out.parent.mkdir(parents=True, exist_ok=True)
    json_out.write_text(json.dumps(summary, allow_nan=False) + "\n", encoding="utf-8")
    print(format_comparison(comparison))
    for fig in figures:
        print(f"figure       {fig}")
    print(f"report       {report}")


def _report(out: Path, bag: Path, seen: dict[str, Any], gyro_noise_density: float) -> None:
    """The comparison of the bag (report, figures, JSON), the same fit on the noisy
    gyro, and the online estimator's last word.

    Raises:
        NutationSimError: the bag cannot be read or its decay cannot be fitted.
    """
    from nutation_sim.report.comparison import compare_bag

    report = out / "report.md"
    _compare(bag, report, out / "figures", out / "comparison.json")
    (out / "online_estimate.json").write_text(json.dumps(seen, indent=2))
    # The same fit on the noisy gyro (/imu): what a real sensor would give.
    imu = compare_bag(bag, topic="/imu")
    (out / "comparison_imu.json").write_text(json.dumps(imu.to_dict(), indent=2))
    if imu.fit.t_hat is not None and imu.fit.t_hat_interval is not None:
        print(
            f"from a flight-like gyro (/imu: ARW {gyro_noise_density:g} rad/s/sqrt(Hz), "
            f"ADXRS453-class bias instability, turn-on bias and LSB): "
            f"t_hat = {imu.fit.t_hat:.3f} s, {_interval_text(*imu.fit.t_hat_interval)}"
            + _bias_text(imu.fit.bias_q, imu.fit.bias_r)
        )
    est = seen["online_estimate"]
    if est is not None and est["t_hat"] is not None:
        error = est["relative_error"]
        print(
            f"online estimator (ekf, at the end): t_hat = {est['t_hat']:.3f} s, "
            f"{_interval_text(*est['t_hat_interval'])}"
            + (f", relative error {error:+.2%}" if error is not None else "")
        )
    print(f"report:  {report}")
    for fig in sorted((out / "figures").glob("*.png")):
        print(f"figure:  {fig}")
    print(f"logs:    {out}/*.log")


def run(args: argparse.Namespace) -> int:
    """Run the demo with the options of ``nutation-sim demo`` (:mod:`nutation_sim.cli.demo`).

    Returns:
        0: the suite ran and the report was written.

    Raises:
        NutationSimError: a bad option, a failed run or a bag that cannot be compared.
    """
    _check_arguments(args)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in os.environ:
        # 51..100: apart from the tests' 1..50, inside the range Linux DDS ports allow.
        os.environ["ROS_DOMAIN_ID"] = str(51 + os.getpid() % 50)
    out: Path = args.out
    settings = DemoSettings(
        params_file=args.params or shipped_config(),
        bag=out / "bag",
        log_dir=out,
        duration=args.duration,
        impulse_time=args.impulse_time,
        initial_r=args.initial_r,
        time_scale=args.time_scale,
        publish_rate=args.rate,
        gyro_noise_density=args.gyro_noise_density,
        timeout=args.timeout,
    )
    if settings.bag.exists():
        shutil.rmtree(settings.bag)  # the demo's own output from an earlier run
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"demo: running the suite on {settings.params_file.name} "
        f"(ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']})"
    )
    start = time.monotonic()
    seen = run_suite(settings)
    print(f"demo: suite ran in {time.monotonic() - start:.1f} s wall; bag {settings.bag}")
    _report(out, settings.bag, seen, args.gyro_noise_density)
    return 0
