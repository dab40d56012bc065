"""The README's main job (``make demo``): the suite on the paper's spin-table test.

1. starts the ``recorder`` and the ``estimator`` as separate processes, then the
   ``dynamics`` node publishing /clock, accelerated (``--time-scale``);
2. once every node sees the others (waiting on the ROS graph, not on a timer) it
   resets the dynamics to t = 0 and, like the paper's test, applies an angular
   impulse at t = 1 s that starts the coning;
3. runs to ``--duration`` seconds of simulation time, then stops the nodes with
   SIGINT (the recorder closes its bag cleanly);
4. compares the bag with the analytic prediction (``nutation-sim compare``) and
   writes the report, its JSON and the figures to ``--out``.

    python -m nutation_sim.demo --out out/demo
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nutation_sim.errors import NutationSimError
from nutation_sim.paramfile import load_parameters


class DemoError(NutationSimError):
    """The demo could not run to the end."""


def _share_and_lib() -> tuple[Path, Path]:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    return (
        Path(get_package_share_directory("nutation_sim")),
        Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim",
    )


class _Process:
    """A node started as a process, with its log captured to a file."""

    def __init__(self, name: str, argv: list[str], log_dir: Path) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log = self.log_path.open("w")
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT)

    def check_alive(self) -> None:
        code = self.proc.poll()
        if code is not None:
            tail = self.log_path.read_text(errors="replace").strip().splitlines()[-5:]
            raise DemoError(
                f"{self.name} exited early with code {code}: " + " | ".join(tail)
                if tail
                else f"{self.name} exited early with code {code}"
            )

    def stop(self, timeout: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return int(self.proc.returncode)


def run_suite(
    *,
    params_file: Path,
    bag: Path,
    log_dir: Path,
    duration: float,
    impulse_time: float,
    initial_r: float,
    time_scale: float,
    publish_rate: float,
    gyro_noise_density: float,
    timeout: float,
) -> dict[str, Any]:
    """Run dynamics, estimator and recorder; return what the demo saw over ROS."""
    import rclpy
    from nutation_msgs.msg import DamperState, DecayEstimate
    from nutation_msgs.srv import ApplyImpulse
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    params, _, _ = load_parameters(params_file, "dynamics")
    impulse_z = params.inertia_transverse * initial_r  # [N m s]: r jumps by initial_r
    _, lib = _share_and_lib()
    common = ["--ros-args", "--params-file", str(params_file)]
    sim_time = ["-p", "use_sim_time:=true"]
    procs: list[_Process] = []
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("demo", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen: dict[str, Any] = {"t": 0.0, "estimate": None, "states": 0}

    def on_state(msg: Any) -> None:
        seen["t"] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        seen["states"] += 1

    def on_estimate(msg: Any) -> None:
        seen["estimate"] = msg

    node.create_subscription(DamperState, "damper_state", on_state, 100)
    node.create_subscription(DecayEstimate, "decay_estimate", on_estimate, 10)
    reset: Any = node.create_client(Trigger, "reset")
    impulse: Any = node.create_client(ApplyImpulse, "apply_impulse")
    set_parameters: Any = node.create_client(SetParameters, "dynamics/set_parameters")

    def spin_until(what: str, condition: Any, limit: float) -> None:
        deadline = time.monotonic() + limit
        while not condition():
            for p in procs:
                p.check_alive()
            if time.monotonic() > deadline:
                raise DemoError(f"timed out after {limit:.0f} s waiting for {what}")
            executor.spin_once(timeout_sec=0.02)

    def call(client: Any, request: Any) -> Any:
        spin_until(f"service {client.srv_name}", client.service_is_ready, timeout)
        future = client.call_async(request)
        spin_until(f"reply of {client.srv_name}", future.done, timeout)
        return future.result()

    try:
        procs.append(
            _Process(
                "recorder",
                [str(lib / "recorder"), *common, *sim_time, "-p", f"output:={bag}"],
                log_dir,
            )
        )
        procs.append(_Process("estimator", [str(lib / "estimator"), *common, *sim_time], log_dir))
        spin_until(
            "the estimator to subscribe to damper_state",
            lambda: node.count_subscribers("damper_state") >= 2,
            timeout,
        )
        procs.append(
            _Process(
                "dynamics",
                [
                    str(lib / "dynamics"),
                    *common,
                    "-p",
                    "clock_mode:=publish",
                    "-p",
                    f"time_scale:={time_scale!r}",
                    "-p",
                    f"publish_rate:={publish_rate!r}",
                    "-p",
                    "initial.r:=0.0",
                    "-p",
                    "paused:=true",
                    # The demo, the estimator and the recorder: time starts only once
                    # the dynamics' publisher has matched all three.
                    "-p",
                    "wait_for_subscribers:=3",
                    "-p",
                    f"imu.gyro_noise_density:={gyro_noise_density!r}",
                ],
                log_dir,
            )
        )
        # The dynamics starts paused. The recorder subscribes once it sees a
        # publisher (it learns the type from the graph, as rosbag2 does); when
        # everyone listens, time starts at t = 0 and the bag holds the whole run.
        spin_until(
            "the recorder to subscribe to damper_state",
            lambda: node.count_subscribers("damper_state") >= 3,
            timeout,
        )
        call(reset, Trigger.Request())
        # Like the paper's test: the impulse lands at exactly t = impulse_time.
        req = ApplyImpulse.Request()
        req.impulse.z = impulse_z
        req.time = impulse_time
        reply = call(impulse, req)
        if not reply.success:
            raise DemoError(f"the impulse was refused: {reply.message}")
        unpause = SetParameters.Request(
            parameters=[Parameter("paused", value=False).to_parameter_msg()]
        )
        reply = call(set_parameters, unpause)
        if not reply.results[0].successful:
            raise DemoError(f"could not start the dynamics: {reply.results[0].reason}")
        wall = duration / time_scale if time_scale > 0 else duration
        spin_until(f"t = {duration} s", lambda: seen["t"] >= duration, timeout + 2 * wall)
        # Let the estimator publish once more at the final time.
        last = seen["estimate"]
        spin_until("a final decay_estimate", lambda: seen["estimate"] is not last, timeout)
    finally:
        codes = {}
        # The dynamics first (no new data), then the recorder closes its bag.
        for p in sorted(procs, key=lambda p: {"dynamics": 0, "estimator": 1}.get(p.name, 2)):
            codes[p.name] = p.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    bad = {k: v for k, v in codes.items() if v != 0}
    if bad:
        raise DemoError(f"nodes exited with errors {bad}; logs in {log_dir}")
    est = seen["estimate"]
    return {
        "impulse": {"time": impulse_time, "angular_impulse_z": impulse_z, "initial_r": initial_r},
        "states_seen": seen["states"],
        "online_estimate": None
        if est is None
        else {
            "status": int(est.status),
            "method": est.method,
            "alpha": est.alpha,
            "alpha_std": est.alpha_std,
            "t_hat": est.t_hat if est.has_t_hat else None,
            "t_hat_interval": [
                est.t_hat_lower,
                est.t_hat_upper if est.t_hat_upper_bounded else None,
            ],
            "t_hat_predicted": est.t_hat_predicted if est.has_prediction else None,
            "relative_error": est.relative_error if est.has_prediction else None,
            "samples": est.samples,
            "converged": bool(est.converged),
        },
        "exit_codes": codes,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="nutation-sim-demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--params", type=Path, help="parameter YAML (default: spin_table.yaml)")
    parser.add_argument("--duration", type=float, default=16.0, help="simulated time [s]")
    parser.add_argument("--impulse-time", type=float, default=1.0, help="impulse time [s]")
    parser.add_argument(
        "--initial-r", type=float, default=0.3, help="r just after the impulse [rad/s]"
    )
    parser.add_argument("--time-scale", type=float, default=8.0, help="sim s per wall s")
    parser.add_argument("--rate", type=float, default=200.0, help="output rate [Hz]")
    parser.add_argument(
        "--gyro-noise-density",
        type=float,
        default=1e-3,
        help="gyro white noise of the imu topic [rad/s/sqrt(Hz)]",
    )
    parser.add_argument("--timeout", type=float, default=60.0, help="discovery timeout [s]")
    args = parser.parse_args(argv)
    for name in ("duration", "impulse_time", "initial_r", "time_scale", "rate", "timeout"):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0:
            parser.error(f"--{name.replace('_', '-')} must be a positive number, got {value}")
    if args.impulse_time >= args.duration:
        parser.error("--impulse-time must be before the end of --duration")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in os.environ:
        # 51..100: apart from the tests' 1..50, inside the range Linux DDS ports allow.
        os.environ["ROS_DOMAIN_ID"] = str(51 + os.getpid() % 50)
    try:
        share, _ = _share_and_lib()
        params_file = args.params or share / "config" / "spin_table.yaml"
        out: Path = args.out
        bag = out / "bag"
        if bag.exists():
            shutil.rmtree(bag)  # the demo's own output from an earlier run
        out.mkdir(parents=True, exist_ok=True)
        print(
            f"demo: running the suite on {params_file.name} "
            f"(ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']})"
        )
        start = time.monotonic()
        seen = run_suite(
            params_file=params_file,
            bag=bag,
            log_dir=out,
            duration=args.duration,
            impulse_time=args.impulse_time,
            initial_r=args.initial_r,
            time_scale=args.time_scale,
            publish_rate=args.rate,
            gyro_noise_density=args.gyro_noise_density,
            timeout=args.timeout,
        )
        print(f"demo: suite ran in {time.monotonic() - start:.1f} s wall; bag {bag}")
        from nutation_sim.cli.main import main as cli_main

        report = out / "report.md"
        code = cli_main(
            [
                "compare",
                str(bag),
                "--plot",
                str(out / "figures"),
                "--report",
                str(report),
                "--json-out",
                str(out / "comparison.json"),
            ]
        )
        if code != 0:
            return code
        (out / "online_estimate.json").write_text(json.dumps(seen, indent=2))
        # The same fit on the noisy gyro (/imu): what a real sensor would give.
        from nutation_sim.report.comparison import compare_bag

        imu = compare_bag(bag, topic="/imu")
        (out / "comparison_imu.json").write_text(json.dumps(imu.to_dict(), indent=2))
        if imu.fit.t_hat is not None and imu.fit.t_hat_interval is not None:
            lo, hi = imu.fit.t_hat_interval
            print(
                f"from the noisy gyro (/imu, {args.gyro_noise_density:g} rad/s/sqrt(Hz)): "
                f"t_hat = {imu.fit.t_hat:.3f} s, 95 % [{lo:.3f}, "
                f"{hi if hi is not None else math.inf:.3f}] s"
            )
        est = seen["online_estimate"]
        if est is not None and est["t_hat"] is not None:
            lo, hi = est["t_hat_interval"]
            print(
                f"online estimator (ekf, at the end): t_hat = {est['t_hat']:.3f} s, "
                f"95 % [{lo:.3f}, {hi if hi is not None else math.inf:.3f}] s"
                + (
                    f", relative error {est['relative_error']:+.2%}"
                    if est["relative_error"] is not None
                    else ""
                )
            )
        print(f"report:  {report}")
        for fig in sorted((out / "figures").glob("*.png")):
            print(f"figure:  {fig}")
        print(f"logs:    {out}/*.log")
    except NutationSimError as exc:
        print(f"demo: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
