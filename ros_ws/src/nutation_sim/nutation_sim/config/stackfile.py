"""Stack description files: the satellite on its parent vehicle before separation.

A stack file is YAML with one top-level ``stack`` mapping (SI units)::

    stack:
      satellite: spin_table.yaml  # the satellite's ROS parameter file: its damper
      model: coupled              # paper | coupled
      mount: free                 # free (in flight) | pivot
      mass: 49.76                 # M, stack mass without the slider [kg]
      inertia: {spin: 1.08, transverse: 5.93}  # about the stack's centre of mass [kg m^2]
      slider_offset: 0.48         # a, stack centre of mass to the slider's neutral point [m]
      spin_rate: 18.85            # p [rad/s]; optional, default the satellite's
      separation_time: 150.0      # end of spin-up to separation [s]
      lateral_rate: 0.01          # lateral body rate spin-up leaves, r(0) [rad/s]

``satellite`` is resolved against the stack file's directory, then against the
shipped ``config/``. :func:`load_stack` returns the
:class:`~nutation_sim.core.stack.Stack` and the satellite's
:class:`~nutation_sim.core.params.DamperParameters`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.shipped import shipped_config
from nutation_sim.core.params import DamperParameters
from nutation_sim.core.stack import Stack
from nutation_sim.errors import InputFileError, ParameterError

__all__ = ["STACK_KEYS", "load_stack", "stack_from_mapping"]

#: The keys of a ``stack`` mapping (``inertia`` holds spin, transverse, transverse_z).
STACK_KEYS: tuple[str, ...] = (
    "satellite",
    "model",
    "mount",
    "mass",
    "inertia",
    "slider_offset",
    "spin_rate",
    "separation_time",
    "lateral_rate",
)
_INERTIA_KEYS = {"spin": "inertia_spin", "transverse": "inertia_transverse"}
_INERTIA_KEYS["transverse_z"] = "inertia_transverse_z"
_REQUIRED = ("satellite", "inertia", "slider_offset", "separation_time", "lateral_rate")


def _read(path: Path) -> Mapping[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise InputFileError(f"{path}: stack file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot read stack file ({exc})") from exc
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputFileError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from exc
    if not isinstance(document, Mapping) or not isinstance(document.get("stack"), Mapping):
        raise InputFileError(f"{path}: expected a top-level 'stack:' mapping")
    body: Mapping[str, Any] = document["stack"]
    return body


def stack_from_mapping(body: Mapping[str, Any]) -> tuple[Stack, str]:
    """The :class:`Stack` of a ``stack`` mapping and its ``satellite`` file name.

    Raises:
        ParameterError: unknown, missing or invalid keys.
    """
    unknown = sorted(str(k) for k in body if k not in STACK_KEYS)
    if unknown:
        raise ParameterError(
            f"unknown stack key(s) {', '.join(unknown)}; expected {', '.join(STACK_KEYS)}"
        )
    missing = [k for k in _REQUIRED if k not in body]
    if missing:
        raise ParameterError(f"stack needs {', '.join(missing)}")
    inertia = body["inertia"]
    if not isinstance(inertia, Mapping) or not {"spin", "transverse"} <= set(inertia):
        raise ParameterError("stack inertia must be a mapping with spin and transverse [kg m^2]")
    bad = sorted(str(k) for k in inertia if k not in _INERTIA_KEYS)
    if bad:
        raise ParameterError(f"unknown stack inertia key(s) {', '.join(bad)}")
    satellite = body["satellite"]
    if not isinstance(satellite, str) or not satellite:
        raise ParameterError(f"stack satellite must be a parameter file name, got {satellite!r}")
    fields: dict[str, Any] = {_INERTIA_KEYS[k]: v for k, v in inertia.items()}
    fields.update(
        {k: body[k] for k in STACK_KEYS if k in body and k not in ("satellite", "inertia")}
    )
    return Stack(**fields), satellite


def _satellite_path(name: str, stack_path: Path) -> Path:
    local = (stack_path.parent / name).resolve()
    if local.is_file():
        return local
    try:
        return shipped_config(name)
    except ParameterError as exc:
        raise InputFileError(
            f"{stack_path}: satellite file {name!r} is neither next to the stack file "
            "nor shipped in config/"
        ) from exc


def load_stack(path: str | Path) -> tuple[Stack, DamperParameters]:
    """Read a stack file: (the stack, the satellite's parameters with its damper).

    Raises:
        InputFileError: unreadable or malformed file, satellite file not found.
        ParameterError: invalid values, with the file name in front.
    """
    file = Path(path)
    body = _read(file)
    try:
        stack, satellite_name = stack_from_mapping(body)
    except ParameterError as exc:
        raise ParameterError(f"{file}: {exc}") from exc
    satellite, _, _ = load_parameters(_satellite_path(satellite_name, file))
    return stack, satellite
