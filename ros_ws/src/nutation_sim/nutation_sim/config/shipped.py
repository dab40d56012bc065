"""The configuration the package ships (``config/*.yaml``) and where it is installed.

Every default the suite uses for a named case comes from these files; code finds
them here, never by typing their values out.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core.integrator import InitialState
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

__all__ = ["DEFAULT_BODY_MASS", "installed_paths", "shipped_config", "spin_table"]

#: Hub mass when the parameter file has none [kg] (the dynamics node's default).
DEFAULT_BODY_MASS = 20.0


def installed_paths() -> tuple[Path, Path]:
    """(share directory, lib/nutation_sim directory) of the installed package, found
    through the ament index as ``ros2 run`` finds executables."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    return (
        Path(get_package_share_directory("nutation_sim")),
        Path(get_package_prefix("nutation_sim")) / "lib" / "nutation_sim",
    )


def shipped_config(name: str = "spin_table.yaml") -> Path:
    """The parameter file ``config/<name>`` the package ships: the installed share
    directory's (found through the ament index), else the source tree's (tests and
    benchmarks run without a sourced workspace). Raises ParameterError when neither
    has it."""
    candidates = [Path(__file__).resolve().parents[2] / "config" / name]
    with contextlib.suppress(ImportError, LookupError, OSError):  # no ament index
        candidates.insert(0, installed_paths()[0] / "config" / name)
    for path in candidates:
        if path.is_file():
            return path
    raise ParameterError(f"config/{name} is neither installed nor in the source tree")


def spin_table(body_mass: float = DEFAULT_BODY_MASS) -> tuple[DamperParameters, InitialState]:
    """The paper's spin-table case as the co-simulation runs it: the shipped
    ``config/spin_table.yaml`` floating free (``mount: free``) with a hub of
    ``body_mass`` [kg] (default 20 kg, 83 slider masses), and the file's initial
    state (r0 = 0.3 rad/s, slider at rest)."""
    params, _, initial = load_parameters(shipped_config())
    return params.replace(mount="free", body_mass=float(body_mass)), initial
