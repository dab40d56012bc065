"""ROS 2 parameter files (YAML) for the damper simulation, read without rclpy.

A ROS 2 parameter file maps node names to ``ros__parameters``::

    /**:                       # wildcard: every node
      ros__parameters:
        model: paper
        spin_rate: 18.85
        inertia: {spin: 1.2, transverse: 1.0}
        ...
    /ns/dynamics:              # a namespaced node; plain "dynamics:" works too
      ros__parameters: {...}

:func:`load_parameter_file` flattens the sections that apply to a node into one
dict of dotted names (``inertia.spin``); :func:`parameters_from_mapping` turns that
into :class:`~nutation_sim.core.DamperParameters`, the model name and the
:class:`~nutation_sim.core.InitialState`, using exactly the parameter names the
dynamics node declares.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import (
    DamperParameters,
    Model,
    check_model,
    ros_parameter_names,
    unset_if_zero,
)
from nutation_sim.errors import InputFileError, ParameterError

__all__ = [
    "IGNORED_KEYS",
    "IGNORED_PREFIXES",
    "INITIAL_KEYS",
    "PHYSICS_KEYS",
    "hub_inertia",
    "load_parameter_file",
    "load_parameters",
    "parameters_from_mapping",
]

#: Physical parameters (DamperParameters, by ROS name) and the model choice.
PHYSICS_KEYS: tuple[str, ...] = ("model", *ros_parameter_names())
#: Initial conditions of the dynamics node [rad/s, m, m/s].
INITIAL_KEYS: tuple[str, ...] = ("initial.q", "initial.r", "initial.y", "initial.y_dot")
#: Node-only parameters that carry no physics and are ignored here.
IGNORED_KEYS: frozenset[str] = frozenset(
    {"publish_rate", "time_scale", "clock_mode", "frame_id", "seed", "use_sim_time"}
)
IGNORED_PREFIXES: tuple[str, ...] = ("imu.",)
#: The paper's groups, derived from the SI values. Bags and messages carry them
#: for readers; here they are checked against the SI values, never used instead.
DERIVED_KEYS: tuple[str, ...] = ("inertia_ratio", "mass_ratio", "frequency_ratio", "damping_ratio")

_WILDCARDS = ("/**", "**")


def _flatten(prefix: str, value: Any, out: dict[str, Any], path: Path) -> None:
    if isinstance(value, Mapping):
        for key, sub in value.items():
            if not isinstance(key, str):
                raise InputFileError(f"{path}: parameter name {key!r} is not a string")
            _flatten(f"{prefix}.{key}" if prefix else key, sub, out, path)
    else:
        out[prefix] = value


def _node_matches(section: str, node_name: str) -> bool:
    if section in _WILDCARDS:
        return True
    wanted = node_name.strip("/")
    name = section.strip("/")
    if name.startswith("**/"):  # "/**/dynamics": the node in any namespace
        return name[3:] == wanted.rsplit("/", 1)[-1]
    # "dynamics" matches "/ns/dynamics"; "/ns/dynamics" must match exactly.
    return name == wanted or ("/" not in name and wanted.rsplit("/", 1)[-1] == name)


def load_parameter_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Read a ROS 2 parameter YAML file into a flat dict of dotted names.

    Args:
        path: the file.
        node_name: the node to read for (``'dynamics'`` or ``'/ns/dynamics'``);
            None reads every section, which must then not contradict each other.
    Returns:
        ``{'spin_rate': 18.85, 'inertia.spin': 1.2, ...}``; wildcard sections
        first, then node sections, later ones overriding.
    Raises:
        InputFileError: missing or unreadable file, bad YAML, wrong layout.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise InputFileError(f"{file}: parameter file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{file}: cannot read parameter file ({exc})") from exc
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise InputFileError(f"{file}: not valid YAML ({detail})") from exc
    if not isinstance(document, Mapping) or not document:
        raise InputFileError(
            f"{file}: expected 'node_name: {{ros__parameters: {{...}}}}' at the top level"
        )
    sections: list[tuple[str, dict[str, Any]]] = []
    for section, body in document.items():
        if not isinstance(section, str):
            raise InputFileError(f"{file}: node name {section!r} is not a string")
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise InputFileError(f"{file}: section {section!r} has no 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, Mapping):
            raise InputFileError(f"{file}: {section}.ros__parameters is not a mapping")
        flat: dict[str, Any] = {}
        _flatten("", params, flat, file)
        sections.append((section, flat))
    # Wildcards apply first so that a node's own section overrides them, as in ROS.
    sections.sort(key=lambda item: item[0] not in _WILDCARDS)
    merged: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for section, flat in sections:
        if node_name is not None and not _node_matches(section, node_name):
            continue
        for key, value in flat.items():
            if (
                node_name is None
                and key in merged
                and merged[key] != value
                and section not in _WILDCARDS
                and origin[key] not in _WILDCARDS
            ):
                raise InputFileError(
                    f"{file}: {key!r} differs between sections {origin[key]!r} and "
                    f"{section!r}; say which node to read"
                )
            merged[key] = value
            origin[key] = section
    return merged


def _ignored(key: str, extra: frozenset[str]) -> bool:
    return key in IGNORED_KEYS or key in extra or key.startswith(IGNORED_PREFIXES)


def _float(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"parameter {key} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f"parameter {key} must be finite, got {value!r}")
    return number


def parameters_from_mapping(
    mapping: Mapping[str, Any], *, ignore: Iterable[str] = ()
) -> tuple[DamperParameters, Model, InitialState]:
    """Turn flat ROS parameters into (DamperParameters, model, InitialState).

    Names: model (paper|coupled), mount (pivot|free), spin_rate, inertia.spin,
    inertia.transverse, inertia.transverse_z, slider.mass, slider.offset,
    slider.stiffness, slider.damping, slider.travel, body.mass, initial.q,
    initial.r, initial.y, initial.y_dot. Node-only keys (:data:`IGNORED_KEYS`,
    ``imu.*`` and ``ignore``) are skipped; any other key is taken for a misspelt
    physics parameter and rejected, with the nearest valid name suggested.
    ``inertia.transverse_z`` or ``body.mass`` of 0 mean "not set".

    Raises:
        ParameterError: unknown key, missing or invalid value.
    """
    extra = frozenset(ignore)
    physics: dict[str, Any] = {}
    initial: dict[str, float] = {}
    model: Model = "paper"
    known = (*PHYSICS_KEYS, *INITIAL_KEYS)
    derived: dict[str, float] = {}
    for key, value in mapping.items():
        if key in DERIVED_KEYS:
            derived[key] = _float(key, value)
        elif key == "model":
            model = check_model(value)
        elif key in INITIAL_KEYS:
            initial[key.split(".", 1)[1]] = _float(key, value)
        elif key in PHYSICS_KEYS:
            physics[key] = value
        elif not _ignored(key, extra):
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ParameterError(f"unknown parameter {key!r}{hint}")
    if physics.get("inertia.transverse_z") == physics.get("inertia.transverse"):
        # Iz written out equal to Iy (as messages do) is the symmetric body.
        physics.pop("inertia.transverse_z", None)
    params = DamperParameters.from_dict(physics)
    params.check_for_model(model)
    for key, given in derived.items():
        actual = float(getattr(params, key))
        if not math.isclose(given, actual, rel_tol=1e-6, abs_tol=1e-12):
            raise ParameterError(
                f"{key} = {given!r} disagrees with the SI parameters, which give {actual!r}"
            )
    return (
        params,
        model,
        InitialState(
            q=initial.get("q", 0.0),
            r=initial.get("r", 0.0),
            y=initial.get("y", 0.0),
            y_dot=initial.get("y_dot", 0.0),
        ),
    )


def hub_inertia(mapping: Mapping[str, Any]) -> tuple[float, float, float]:
    """(Ix, Iy, Iz) [kg m^2] of ``inertia.spin``, ``inertia.transverse`` and
    ``inertia.transverse_z``, an Iz of 0 (or none given) meaning Iz = Iy, as
    :meth:`~nutation_sim.core.DamperParameters.from_dict` reads it."""
    ix, iy = float(mapping["inertia.spin"]), float(mapping["inertia.transverse"])
    iz = unset_if_zero("inertia_transverse_z", mapping.get("inertia.transverse_z"))
    return ix, iy, iy if iz is None else float(iz)


def load_parameters(
    path: str | Path, node_name: str | None = None, *, ignore: Iterable[str] = ()
) -> tuple[DamperParameters, Model, InitialState]:
    """:func:`load_parameter_file` then :func:`parameters_from_mapping`.

    A ParameterError is re-raised with the file name in front.
    """
    mapping = load_parameter_file(path, node_name)
    try:
        return parameters_from_mapping(mapping, ignore=ignore)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from exc
