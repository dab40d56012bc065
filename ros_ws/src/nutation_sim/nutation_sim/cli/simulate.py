"""``nutation-sim simulate``: run either model without ROS and record a suite bag.

The bag has exactly the recorder node's layout (:mod:`nutation_sim.suite.writer`):
``/damper_state`` and ``/imu`` at every output step, ``/decay_prediction`` once at
t = 0 with latched QoS, and the run info (parameters, model, initial state, analytic
prediction). Impulses (``--impulse T:X,Y,Z``, body axes) reproduce the paper's spin-table
test, which applied one at t = 1 s.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

from nutation_sim.cli.predict import add_parameter_arguments, parameters_from_args
from nutation_sim.core.analytic import Prediction, predict
from nutation_sim.core.gyro import GyroSpec
from nutation_sim.core.integrator import simulate
from nutation_sim.errors import ParameterError

__all__ = ["SCENARIO_KEY", "parse_impulse", "register", "run"]

#: custom_data key holding the scenario (duration, rate, impulses, noise) as JSON.
SCENARIO_KEY = "nutation_sim.scenario"


def parse_impulse(text: str) -> tuple[float, tuple[float, float, float]]:
    """``T:X,Y,Z`` -> (T [s], (X, Y, Z) [N m s]); raises ParameterError."""
    head, sep, tail = text.partition(":")
    parts = tail.split(",")
    if not sep or len(parts) != 3:
        raise ParameterError(
            f"--impulse {text!r}: expected T:X,Y,Z (time [s], angular impulse in body "
            "axes [N m s]), e.g. 1.0:0,0,0.12"
        )
    try:
        t = float(head)
        values = tuple(float(v) for v in parts)
    except ValueError:
        raise ParameterError(f"--impulse {text!r}: not numbers (expected T:X,Y,Z)") from None
    if not all(math.isfinite(v) for v in (t, *values)):
        raise ParameterError(f"--impulse {text!r}: values must be finite")
    if t < 0.0:
        raise ParameterError(f"--impulse {text!r}: the time must be >= 0 s")
    return t, (values[0], values[1], values[2])


def _positive_finite(flag: str, value: float, *, allow_zero: bool = False) -> float:
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{flag} must be finite and {bound}, got {value!r}")
    return float(value)


def register(subparsers: Any) -> None:
    """Add the ``simulate`` subcommand."""
    parser = subparsers.add_parser(
        "simulate",
        help="integrate a model offline and write a bag in the suite's format",
        description="Integrate the paper's or the coupled model (end stops, impulses) and "
        "record /damper_state, /imu and /decay_prediction in a rosbag2 MCAP bag, with the "
        "run's parameters and prediction stored in it.",
    )
    add_parameter_arguments(parser)
    run_group = parser.add_argument_group("run")
    run_group.add_argument("--out", type=Path, required=True, metavar="BAG", help="bag directory")
    run_group.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    run_group.add_argument(
        "--duration", type=float, default=10.0, metavar="S", help="simulated time [s] (10)"
    )
    run_group.add_argument(
        "--rate", type=float, default=100.0, metavar="HZ", help="output rate [Hz] (100)"
    )
    run_group.add_argument(
        "--impulse",
        action="append",
        default=[],
        metavar="T:X,Y,Z",
        help="angular impulse [N m s] in body axes at time T [s]; repeatable",
    )
    run_group.add_argument(
        "--gyro-noise-density",
        type=float,
        default=0.0,
        metavar="N",
        help="white noise on the /imu rates [rad/s/sqrt(Hz)] (0)",
    )
    run_group.add_argument("--seed", type=int, default=0, help="seed of the gyro noise (0)")
    run_group.add_argument(
        "--gyro",
        action="append",
        default=[],
        metavar="TERM=VALUE",
        help="a flight-like gyro term (core.gyro.GyroSpec, SI units; vectors as a,b,c): "
        "angle_random_walk [rad/s/sqrt(Hz)], bias_instability [rad/s], "
        "bias_correlation_time [s], rate_random_walk [rad/s^2/sqrt(Hz)], turn_on_bias, "
        "scale_factor [ppm], misalignment (9 values) [rad], quantization, saturation "
        "[rad/s], rate [Hz], timestamp_jitter [s], drop_probability; repeatable",
    )
    run_group.add_argument(
        "--imu-position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="accelerometer mounting point in body axes [m]: /imu then carries the "
        "specific force there",
    )
    run_group.add_argument(
        "--namespace", default="", metavar="NS", help="topic namespace, e.g. sat1 -> /sat1/imu"
    )
    run_group.add_argument(
        "--restitution",
        type=float,
        default=0.5,
        metavar="E",
        help="coefficient of restitution of the end stops (0.5)",
    )
    run_group.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)


_GYRO_VECTORS = {"turn_on_bias": 3, "scale_factor": 3, "misalignment": 9}
_GYRO_SCALARS = {
    "angle_random_walk",
    "bias_instability",
    "bias_correlation_time",
    "rate_random_walk",
    "quantization",
    "saturation",
    "rate",
    "timestamp_jitter",
    "drop_probability",
}


def gyro_terms(items: list[str]) -> dict[str, Any]:
    """``--gyro TERM=VALUE`` items as GyroSpec keyword arguments (ParameterError if bad)."""
    terms: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not (name in _GYRO_SCALARS or name in _GYRO_VECTORS):
            raise ParameterError(
                f"--gyro {item!r}: expected TERM=VALUE with TERM one of "
                f"{', '.join(sorted(_GYRO_SCALARS | set(_GYRO_VECTORS)))}"
            )
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise ParameterError(f"--gyro {item!r}: {text!r} is not a number") from None
        want = _GYRO_VECTORS.get(name, 1)
        if len(values) != want:
            raise ParameterError(f"--gyro {name} needs {want} value(s), got {len(values)}")
        terms[name] = tuple(values) if name in _GYRO_VECTORS else values[0]
    return terms


def _scenario_gyro(scenario: dict[str, Any]) -> GyroSpec:
    """The scenario's gyro (its JSON form back to a GyroSpec)."""
    terms: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in scenario["gyro"].items()
    }
    return GyroSpec(**terms, seed=scenario["seed"])


def _scenario_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The run's settings, checked (SI: s, Hz, rad/s/sqrt(Hz), N m s).

    Raises:
        ParameterError: a value out of range, or an impulse after the end of the run.
    """
    duration = _positive_finite("--duration", args.duration)
    rate = _positive_finite("--rate", args.rate)
    density = _positive_finite("--gyro-noise-density", args.gyro_noise_density, allow_zero=True)
    if not 0.0 <= args.restitution <= 1.0:
        raise ParameterError(f"--restitution must be in [0, 1], got {args.restitution!r}")
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    gyro = gyro_terms(args.gyro)
    gyro.setdefault("angle_random_walk", density)
    GyroSpec(**gyro, seed=int(args.seed))  # validates every term
    position = args.imu_position
    if position is not None and not all(math.isfinite(v) for v in position):
        raise ParameterError(f"--imu-position must be finite [m], got {position!r}")
    impulses = [parse_impulse(text) for text in args.impulse]
    for t_imp, _ in impulses:
        if t_imp > duration:
            raise ParameterError(
                f"impulse at {t_imp:g} s is after the end of the run ({duration:g} s)"
            )
    return {
        "duration": duration,
        "rate": rate,
        "impulses": [[t, list(v)] for t, v in impulses],
        "gyro_noise_density": gyro["angle_random_walk"],
        "gyro": {k: list(v) if isinstance(v, tuple) else v for k, v in gyro.items()},
        "imu_position": None if position is None else [float(v) for v in position],
        "seed": int(args.seed),
        "restitution": float(args.restitution),
    }


def _print_summary(summary: dict[str, Any], prediction: Prediction) -> None:
    print(
        f"wrote {summary['bag']}: {summary['samples']} samples ({summary['duration']:g} s at "
        f"{summary['rate']:g} Hz), {summary['model']} model"
    )
    print(f"topics       {', '.join(summary['topics'])}")
    if summary["impulses"]:
        listed = "; ".join(
            f"{t:g} s: ({v[0]:g}, {v[1]:g}, {v[2]:g}) N m s" for t, v in summary["impulses"]
        )
        print(f"impulses     {listed}")
    t_hat, approx = prediction.t_hat, prediction.t_hat_approx
    print(
        "t_hat        "
        + ("none (the nutation does not decay)" if t_hat is None else f"{t_hat:.6g} s")
        + " predicted"
        + ("" if approx is None else f" (paper F/2: {approx:.6g} s)")
    )
    if prediction.t_grow is not None:  # a minor-axis spinner: the nutation grows
        print(f"t_grow       {prediction.t_grow:.6g} s predicted (to 10 x, ln 10 / alpha)")
    print(f"end stops    {summary['contacts']} contact(s)")
    print(f"elapsed      {summary['elapsed']:.2f} s")


def run(args: argparse.Namespace) -> int:
    """Simulate, write the bag and print a summary; returns the exit code."""
    from nutation_sim.suite.writer import write_trajectory_bag

    params, model, initial, _ = parameters_from_args(args)
    scenario = _scenario_from_args(args)
    duration, rate = scenario["duration"], scenario["rate"]
    impulses = [(t, tuple(v)) for t, v in scenario["impulses"]]
    prediction = predict(params, model, initial.r if initial.r != 0.0 else None)
    started = time.monotonic()
    traj = simulate(
        params,
        model,
        initial,
        duration=duration,
        rate=rate,
        impulses=impulses,
        restitution=scenario["restitution"],
    )
    bag = write_trajectory_bag(
        args.out,
        traj,
        prediction,
        initial,
        overwrite=args.overwrite,
        namespace=args.namespace,
        gyro_noise_density=scenario["gyro_noise_density"],
        rate=rate,
        seed=scenario["seed"],
        custom_data={SCENARIO_KEY: json.dumps(scenario, sort_keys=True)},
        gyro=_scenario_gyro(scenario),
        imu_position=scenario["imu_position"],
    )
    names = ("damper_state", "imu", "decay_prediction")
    summary = {
        "bag": str(args.out),
        "model": model,
        "samples": int(traj.t.size),
        "messages": {
            "damper_state": bag.counts.damper_state,
            "imu": bag.counts.imu,
            "decay_prediction": bag.counts.decay_prediction,
        },
        "topics": [bag.topic(n) for n in names],
        "duration": duration,
        "rate": rate,
        "impulses": scenario["impulses"],
        "t_hat_predicted": prediction.t_hat,
        "t_hat_approx": prediction.t_hat_approx,
        "regime": prediction.regime,
        "t_grow_predicted": prediction.t_grow,
        "contacts": int(traj.need("contact_count")[-1]) if traj.t.size else 0,
        "elapsed": time.monotonic() - started,
    }
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        _print_summary(summary, prediction)
    return 0
