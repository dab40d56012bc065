"""``nutation-sim predict``: the analytic decay (or growth) prediction for one
parameter set, or with ``--stack FILE`` for the satellite on its upper stage before
separation (the growth and the nutation angle at separation).

Parameters come from a ROS parameter file (``--params``), from the paper's
dimensionless groups, or from SI values; flags override the file. The helpers
:func:`add_parameter_arguments` and :func:`parameters_from_args` are shared with the
``simulate``, ``sweep`` and ``tune`` subcommands.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.stackfile import load_stack
from nutation_sim.core.analytic import Prediction, predict
from nutation_sim.core.analytic.prediction import regime_note
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import DEFAULT_SLIDER_TRAVEL, MODELS, MOUNTS, DamperParameters, Model
from nutation_sim.core.serialise import finite_or_none
from nutation_sim.core.stack import StackPrediction, predict_stack
from nutation_sim.errors import ParameterError

__all__ = [
    "add_parameter_arguments",
    "parameters_from_args",
    "register",
    "run",
]

# Flag dest -> (flag, unit, help). Groups determine some SI values and vice versa.
_GROUP_FLAGS = {
    "inertia_ratio": ("--inertia-ratio", "1", "sigma = Ix / Iy"),
    "mass_ratio": ("--mass-ratio", "1", "mu = m a^2 / Iy"),
    "frequency_ratio": ("--frequency-ratio", "1", "omega_n / p"),
    "damping_ratio": ("--damping-ratio", "1", "lambda = c / (2 sqrt(K m))"),
}
# SI flags that the groups determine (given the scale Iy, a and p).
_DETERMINED_SI = {
    "inertia_ratio": "inertia_spin",
    "mass_ratio": "slider_mass",
    "frequency_ratio": "slider_stiffness",
    "damping_ratio": "slider_damping",
}
_SI_FLAGS = {
    "spin_rate": ("--spin-rate", "rad/s", "p, spin rate about x"),
    "inertia_spin": ("--inertia-spin", "kg m^2", "Ix"),
    "inertia_transverse": ("--inertia-transverse", "kg m^2", "Iy (also the scale with groups)"),
    "inertia_transverse_z": ("--inertia-transverse-z", "kg m^2", "Iz (coupled model only)"),
    "slider_mass": ("--slider-mass", "kg", "m"),
    "slider_offset": ("--slider-offset", "m", "a (also the scale with groups)"),
    "slider_stiffness": ("--slider-stiffness", "N/m", "K"),
    "slider_damping": ("--slider-damping", "N s/m", "c"),
    "slider_travel": (
        "--slider-travel",
        "m",
        f"L, end stops at +-L (default {DEFAULT_SLIDER_TRAVEL})",
    ),
    "body_mass": ("--body-mass", "kg", "M, needed with --mount free"),
}
_INITIAL_FLAGS = {
    "initial_q": ("--initial-q", "rad/s", "initial q"),
    "initial_r": ("--initial-r", "rad/s", "initial r, r0"),
    "initial_y": ("--initial-y", "m", "initial slider displacement"),
    "initial_y_dot": ("--initial-y-dot", "m/s", "initial slider velocity"),
}
_DEFAULT_IY = 1.0
_DEFAULT_A = 0.1


def add_parameter_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --params, --model, the group flags, the SI flags and the initial flags."""
    source = parser.add_argument_group("parameters")
    source.add_argument(
        "--params", metavar="FILE", help="ROS 2 parameter YAML file; flags given override it"
    )
    source.add_argument(
        "--model",
        choices=MODELS,
        default=None,
        help="paper (the published equations) or coupled (default: the file's model, else paper)",
    )
    source.add_argument(
        "--mount",
        choices=MOUNTS,
        default=None,
        help="pivot (fixed centre of mass) or free (reduced mass)",
    )
    groups = parser.add_argument_group("the paper's groups (with --spin-rate)")
    for dest, (flag, unit, text) in _GROUP_FLAGS.items():
        groups.add_argument(flag, dest=dest, type=float, metavar="X", help=f"{text} [{unit}]")
    si = parser.add_argument_group("SI values")
    for dest, (flag, unit, text) in _SI_FLAGS.items():
        si.add_argument(flag, dest=dest, type=float, metavar="X", help=f"{text} [{unit}]")
    init = parser.add_argument_group("initial conditions")
    for dest, (flag, unit, text) in _INITIAL_FLAGS.items():
        init.add_argument(flag, dest=dest, type=float, metavar="X", help=f"{text} [{unit}]")


def _given(args: argparse.Namespace, dest: str) -> float | None:
    value = getattr(args, dest, None)
    if value is None:
        return None
    flag = {**_GROUP_FLAGS, **_SI_FLAGS, **_INITIAL_FLAGS}[dest][0]
    if not math.isfinite(value):
        raise ParameterError(f"{flag} must be finite, got {value!r}")
    return float(value)


_SCALE_AND_EXTRA_SI = (
    "spin_rate",
    "inertia_transverse",
    "inertia_transverse_z",
    "slider_offset",
    "slider_travel",
    "body_mass",
)
_REQUIRED_SI = (
    "spin_rate",
    "inertia_spin",
    "inertia_transverse",
    "slider_mass",
    "slider_offset",
    "slider_stiffness",
    "slider_damping",
)


def _fields_from_groups(
    fields: dict[str, Any],
    groups: dict[str, float | None],
    si: dict[str, float | None],
    base: DamperParameters | None,
) -> None:
    """Fill ``fields`` with the SI values the paper's groups determine (Iy and a as
    the scale). Raises ParameterError when a group is missing or an SI flag given
    alongside contradicts it."""
    current = {} if base is None else base.to_groups()
    missing = [_GROUP_FLAGS[d][0] for d, v in groups.items() if v is None and d not in current]
    if "spin_rate" not in fields:
        missing.insert(0, "--spin-rate")
    if missing:
        raise ParameterError(
            "with the paper's groups give all of them (or a --params file): missing "
            + ", ".join(missing)
        )
    chosen = {d: (v if v is not None else current[d]) for d, v in groups.items()}
    from_groups = DamperParameters.from_groups(
        spin_rate=fields["spin_rate"],
        inertia_ratio=chosen["inertia_ratio"],
        mass_ratio=chosen["mass_ratio"],
        frequency_ratio=chosen["frequency_ratio"],
        damping_ratio=chosen["damping_ratio"],
        inertia_transverse=fields.get("inertia_transverse", _DEFAULT_IY),
        slider_offset=fields.get("slider_offset", _DEFAULT_A),
        slider_travel=fields.get("slider_travel", DEFAULT_SLIDER_TRAVEL),
        mount=fields.get("mount", "pivot"),
        body_mass=fields.get("body_mass"),
    )
    derived = from_groups.to_fields()
    for group, dest in _DETERMINED_SI.items():
        value = si[dest]
        expected = float(derived[dest])  # type: ignore[arg-type]
        if value is not None and not math.isclose(value, expected, rel_tol=1e-6):
            raise ParameterError(
                f"{_SI_FLAGS[dest][0]} {value!r} contradicts {_GROUP_FLAGS[group][0]} "
                f"(which gives {expected!r} {_SI_FLAGS[dest][1]}); give one or the other"
            )
    fields.update({k: derived[k] for k in _DETERMINED_SI.values()})
    fields["inertia_transverse"] = derived["inertia_transverse"]
    fields["slider_offset"] = derived["slider_offset"]


def _initial_from_args(args: argparse.Namespace, initial: InitialState) -> InitialState:
    """The file's initial state with the --initial-* flags applied."""
    changes = {
        name: value
        for name in ("q", "r", "y", "y_dot")
        if (value := _given(args, f"initial_{name}")) is not None
    }
    if not changes:
        return initial
    return InitialState(
        q=changes.get("q", initial.q),
        r=changes.get("r", initial.r),
        y=changes.get("y", initial.y),
        y_dot=changes.get("y_dot", initial.y_dot),
        p=initial.p,
        attitude=initial.attitude,
    )


def parameters_from_args(
    args: argparse.Namespace,
) -> tuple[DamperParameters, Model, InitialState, bool]:
    """Resolve the parameter flags into (params, model, initial, initial_r_given).

    Order: the --params file, then the group flags (which keep the file's or the
    flags' Iy and a as the scale), then SI flags. A group flag and the SI flag it
    determines (--inertia-ratio and --inertia-spin, ...) may both be given only if
    they agree. ``initial_r_given`` says whether r0 came from a flag or the file.

    Raises:
        ParameterError: anything invalid, missing or contradictory.
    """
    base: DamperParameters | None = None
    model: Model = "paper"
    initial = InitialState()
    if getattr(args, "params", None):
        base, model, initial = load_parameters(args.params)
    r_from_file = initial.r != 0.0
    if getattr(args, "model", None):
        model = args.model
    groups = {dest: _given(args, dest) for dest in _GROUP_FLAGS}
    si = {dest: _given(args, dest) for dest in _SI_FLAGS}
    fields: dict[str, Any] = {} if base is None else base.to_fields()
    if getattr(args, "mount", None):
        fields["mount"] = args.mount
    fields.update({d: si[d] for d in _SCALE_AND_EXTRA_SI if si[d] is not None})
    if any(v is not None for v in groups.values()):
        _fields_from_groups(fields, groups, si, base)
    else:
        fields.update({d: si[d] for d in _DETERMINED_SI.values() if si[d] is not None})
    missing = [_SI_FLAGS[d][0] for d in _REQUIRED_SI if d not in fields]
    if missing:
        raise ParameterError(
            "parameters incomplete: give --params FILE, or the paper's groups with "
            "--spin-rate, or all SI values; missing " + ", ".join(missing)
        )
    params = DamperParameters(**fields)
    params.check_for_model(model)
    initial = _initial_from_args(args, initial)
    r_given = r_from_file or _given(args, "initial_r") is not None
    return params, model, initial, r_given


def register(subparsers: Any) -> None:
    """Add the ``predict`` subcommand."""
    parser = subparsers.add_parser(
        "predict",
        help="analytic damping time and roots for one parameter set",
        description="Roots of the linearised equations, the damping time t_hat "
        "(to 10 %), the paper's approximations and the optimal omega_n.",
    )
    add_parameter_arguments(parser)
    parser.add_argument(
        "--stack",
        metavar="FILE",
        help="stack file (the satellite on its upper stage before separation): the "
        "growth and the nutation angle at separation, linear and from a nonlinear run; "
        "only --model and --json apply with it",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def _fmt(value: float | None, unit: str, spec: str = ".6g") -> str:
    return "n/a" if value is None else f"{value:{spec}} {unit}"


def _rate_lines(prediction: Prediction) -> list[str]:
    """The decay lines (t_hat) or, for a growing nutation, the growth lines (alpha,
    t_grow, doubling time), each exact and from the paper's F/2."""
    half_f = prediction.damping_factor_approx
    lines = [f"F/2 (paper approx)    {_fmt(half_f, '1/s')} (> 0 decays, < 0 grows)"]
    if prediction.regime == "growth":
        lines.append(f"growth rate alpha     {_fmt(prediction.growth_rate, '1/s')}")
        lines.append(f"t_grow (exact)        {_fmt(prediction.t_grow, 's')} (ln 10 / alpha)")
        lines.append(f"doubling time         {_fmt(prediction.doubling_time, 's')} (ln 2 / alpha)")
        lines.append(f"t_grow (paper F/2)    {_fmt(prediction.t_grow_approx, 's')}")
        if prediction.model == "coupled":
            lines.append(f"t_grow (paper model)  {_fmt(prediction.t_grow_paper, 's')}")
        return lines
    lines.append(f"t_hat (exact)         {_fmt(prediction.t_hat, 's')}")
    lines.append(f"t_hat (paper F/2)     {_fmt(prediction.t_hat_approx, 's')}")
    if prediction.model == "coupled":
        lines.append(f"t_hat (paper model)   {_fmt(prediction.t_hat_paper, 's')}")
    return lines


def format_table(prediction: Prediction) -> str:
    """The human-readable report, units on every line."""
    params = prediction.parameters
    groups = params.to_groups()
    lines = [f"model                 {prediction.model}"]
    lines.append(f"spin rate p           {params.spin_rate:.6g} rad/s")
    lines.append(f"inertia ratio sigma   {groups['inertia_ratio']:.6g} [1]")
    lines.append(f"mass ratio mu         {groups['mass_ratio']:.6g} [1]")
    lines.append(f"frequency ratio       {groups['frequency_ratio']:.6g} [1] (omega_n/p)")
    lines.append(f"damping ratio lambda  {groups['damping_ratio']:.6g} [1]")
    lines.append(f"omega_n               {groups['omega_n']:.6g} rad/s")
    lines.append(f"Omega = p (sigma-1)   {groups['nutation_frequency']:.6g} rad/s")
    for i, root in enumerate(prediction.roots):
        lines.append(f"root {i + 1}                {root.real:+.6g} 1/s {root.imag:+.6g}i rad/s")
    nut = prediction.nutation_root
    lines.append(
        "nutation root         "
        + ("n/a" if nut is None else f"{nut.real:+.6g} 1/s {nut.imag:+.6g}i rad/s")
    )
    lines.append(f"stable                {'yes' if prediction.stable else 'no'}")
    lines.append(f"regime                {prediction.regime} ({regime_note(prediction.regime)})")
    lines.extend(_rate_lines(prediction))
    opt = prediction.omega_n_optimal
    lines.append(
        f"omega_n optimal       {_fmt(opt, 'rad/s')}"
        + ("" if opt is None else f" (omega_n/p = {opt / params.spin_rate:.6g})")
    )
    if prediction.initial_r is not None:
        lines.append(f"initial r0            {prediction.initial_r:.6g} rad/s")
        lines.append(f"y_max (paper approx)  {_fmt(prediction.y_max_approx, 'm')}")
        lines.append(
            f"spin-axis offset      {_fmt(prediction.spin_axis_offset, 'rad')} (r0/(p+Omega))"
        )
        lines.append(
            f"final offset (H)      {_fmt(prediction.final_offset_angle, 'rad')}"
            " (body x to H at start)"
        )
    return "\n".join(lines)


def _deg(angle: float) -> str:
    return f"{angle:.6g} rad ({math.degrees(angle):.4g} deg)"


def format_stack(result: StackPrediction) -> str:
    """The stack report: growth, then the nutation angle at separation, units on
    every line."""
    pred, stack = result.prediction, result.stack
    lines = [
        f"stack                 sigma {result.parameters.inertia_ratio:.6g} [1], "
        f"mu {result.parameters.mass_ratio:.6g} [1], mount {stack.mount}",
        f"separation time       {stack.separation_time:.6g} s",
        f"lateral rate r0       {stack.lateral_rate:.6g} rad/s",
        f"growth factor         {result.growth_factor:.6g} [1] (exp(alpha t_sep))",
        f"nutation at spin-up   {_deg(result.initial_angle)}",
        f"nutation at sep. lin. {_deg(result.angle_linear)}",
        f"nutation at sep. run  {_deg(result.angle_nonlinear)}",
        f"nutation max (run)    {_deg(result.angle_nonlinear_max)}",
        f"slider at sep. lin.   {_fmt(result.slider_amplitude_linear, 'm')}",
        f"slider max (run)      {result.slider_max:.6g} m"
        f" (travel {result.parameters.slider_travel:.6g} m, "
        f"{result.end_stop_contacts} end-stop contacts)",
    ]
    if result.diverged_at is not None:
        lines.append(
            f"run failed at         {result.diverged_at:.6g} s (no finite step; held since)"
        )
    return format_table(pred) + "\n" + "\n".join(lines)


def _run_stack(args: argparse.Namespace) -> int:
    """``predict --stack FILE``: the stack phase's growth and separation angle."""
    given = [
        flag
        for dest, (flag, _, _) in {**_GROUP_FLAGS, **_SI_FLAGS, **_INITIAL_FLAGS}.items()
        if getattr(args, dest, None) is not None
    ]
    if getattr(args, "params", None):
        given.insert(0, "--params")
    if getattr(args, "mount", None):
        given.append("--mount")
    if given:
        raise ParameterError(
            f"--stack takes its parameters from the stack file; drop {', '.join(given)}"
        )
    stack, satellite = load_stack(args.stack)
    if args.model:
        stack = dataclasses.replace(stack, model=args.model)
    result = predict_stack(stack, satellite)
    if args.json:
        print(json.dumps(finite_or_none(result.to_dict()), allow_nan=False))
    else:
        print(format_stack(result))
    return 0


def run(args: argparse.Namespace) -> int:
    """Compute and print the prediction; returns the exit code."""
    if getattr(args, "stack", None):
        return _run_stack(args)
    params, model, initial, r_given = parameters_from_args(args)
    prediction = predict(params, model, initial.r if r_given else None)
    if args.json:
        print(json.dumps(finite_or_none(prediction.to_dict()), allow_nan=False))
    else:
        print(format_table(prediction))
    return 0
