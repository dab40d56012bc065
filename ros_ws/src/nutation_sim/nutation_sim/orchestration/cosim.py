"""Running a co-simulation over ROS 2 as separate processes, and reading its bag.

Used by ``nutation-sim cosim`` (and the proof-table script): recorder and
``damper`` first, then the host, which holds step 0 until the damper and the
recorder listen; the host ends itself after ``duration``; then the damper and the
recorder are stopped (SIGINT: the bag is closed cleanly) and the bag is compared
with the coupled free-floating prediction (:func:`nutation_sim.report.comparison.compare_bag`,
what ``nutation-sim compare`` runs).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nutation_sim.errors import ParameterError
from nutation_sim.orchestration.processes import GraphSession, OrchestrationError

if TYPE_CHECKING:
    from nutation_sim.suite.telemetry import SliderStates

# numpy, the parameter files and the bag readers are imported where they are used:
# the CLI imports this module for HOST_EXECUTABLES on every start.

__all__ = [
    "COSIM_TOPICS",
    "HOST_EXECUTABLES",
    "CosimSettings",
    "run_cosim",
    "summarize_bag",
]

#: What the recorder keeps of a co-simulation (relative names); the launch file's too.
COSIM_TOPICS = ("imu", "slider_state", "body_motion", "damper_wrench", "decay_prediction")
#: Host name (``nutation-sim cosim --host``) -> the node executable that runs it.
HOST_EXECUTABLES: dict[str, str] = {"builtin": "host", "basilisk": "basilisk_host"}


@dataclass(frozen=True)
class CosimSettings:
    """One co-simulation run.

    Attributes: host (``builtin``/``basilisk``) and its executable; params_file
    (None: the installed spin_table.yaml); duration [s]; step [s]; body_mass [kg]
    (None: the file's, else DEFAULT_BODY_MASS); coupling; bag (to write); timeout
    [s] for discovery.
    """

    host: str
    executable: str
    params_file: Path | None
    duration: float
    step: float
    body_mass: float | None
    coupling: str
    bag: Path
    timeout: float = 60.0


def _resolve(settings: CosimSettings) -> tuple[Path, float, Path]:
    from nutation_sim.config.paramfile import load_parameters
    from nutation_sim.config.shipped import DEFAULT_BODY_MASS, installed_paths, shipped_config

    lib = installed_paths()[1]
    params_file = settings.params_file or shipped_config()
    params, _, _ = load_parameters(params_file, ignore=("step", "duration", "wrench_timeout"))
    mass = settings.body_mass or params.body_mass or DEFAULT_BODY_MASS
    exe = lib / settings.executable
    if not exe.exists():
        hint = (
            " (install the Basilisk extra: make setup BASILISK=1)" if "basilisk" in exe.name else ""
        )
        raise ParameterError(f"host executable {exe.name} is not installed{hint}")
    return params_file, float(mass), lib


def _start(
    session: GraphSession, settings: CosimSettings, params_file: Path, mass: float, lib: Path
) -> Any:
    ros = ["--ros-args", "--params-file", str(params_file)]
    topics = "[" + ", ".join(COSIM_TOPICS) + "]"
    session.start(
        "recorder",
        [
            str(lib / "recorder"),
            *ros,
            "-p",
            "use_sim_time:=true",
            "-p",
            f"output:={settings.bag}",
            "-p",
            f"topics:={topics}",
        ],
    )
    session.start(
        "damper",
        [
            str(lib / "damper"),
            *ros,
            "-p",
            f"coupling:={settings.coupling}",
            "-p",
            f"step:={settings.step!r}",
        ],
    )
    node = session.node
    session.spin_until(
        "the damper to subscribe to body_motion",
        lambda: node.count_subscribers("body_motion") >= 1,
        settings.timeout,
    )
    host_args = {
        "step": repr(settings.step),
        "duration": repr(settings.duration),
        "body.mass": repr(mass),
        "wait_for_subscribers": "1",  # the recorder, on imu
    }
    argv = [str(lib / settings.executable), *ros]
    for name, value in host_args.items():
        argv += ["-p", f"{name}:={value}"]
    return session.start("host", argv)


def run_cosim(settings: CosimSettings) -> dict[str, Any]:
    """Run the co-simulation, then read and compare its bag; a JSON-ready summary.

    Raises:
        OrchestrationError: a node died, a wait timed out, or exited with an error.
    """
    params_file, mass, lib = _resolve(settings)
    log_dir = settings.bag.parent / f"{settings.bag.name}-logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    wall0 = time.monotonic()
    with GraphSession("cosim", log_dir) as session:
        try:
            host = _start(session, settings, params_file, mass, lib)
            # The host ends itself after `duration`; the others must stay up meanwhile.
            budget = settings.timeout + 600.0 + 100.0 * settings.duration
            deadline = time.monotonic() + budget
            while host.proc.poll() is None:
                for process in session.processes:
                    if process is not host:
                        process.check_alive()
                if time.monotonic() > deadline:
                    raise OrchestrationError(f"the host did not finish within {budget:.0f} s")
                session.executor.spin_once(timeout_sec=0.05)
        finally:
            codes = session.stop_all(order=("host", "damper", "recorder"))
    wall = time.monotonic() - wall0
    bad = {k: v for k, v in codes.items() if v != 0}
    if bad:
        first = log_dir / f"{next(iter(bad))}.log"
        lines = first.read_text(errors="replace").strip().splitlines() if first.exists() else []
        why = f" ({lines[-1].strip()})" if lines else ""
        raise OrchestrationError(f"nodes exited with errors {bad}{why}; logs in {log_dir}")
    summary = summarize_bag(settings.bag)
    summary.update(
        {
            "host": settings.host,
            "step": settings.step,
            "duration": settings.duration,
            "coupling": settings.coupling,
            "body_mass": mass,
            "params_file": str(params_file),
            "wall_time": wall,
            "exit_codes": codes,
            "log_dir": str(log_dir),
        }
    )
    return summary


def _momentum_drift(comparison: Any, slider: SliderStates) -> float | None:
    """max relative change of |H| about the system's centre of mass over the run,
    from the host's rates and the damper's slider state at the same stamps."""
    import numpy as np

    from nutation_sim.core.cosim import system_angular_momentum
    from nutation_sim.core.effector import SliderConfig

    tel = comparison.telemetry
    params = comparison.parameters
    if params.body_mass is None or tel.p is None:
        return None
    t_imu = np.round((tel.t + comparison.time_origin) * 1e9).astype(np.int64)
    t_sl = np.round(slider.t * 1e9).astype(np.int64)
    common, i_imu, i_sl = np.intersect1d(t_imu, t_sl, return_indices=True)
    if common.size < 2:
        return None
    cfg = SliderConfig.from_parameters(params)
    h = np.array(
        [
            np.linalg.norm(
                system_angular_momentum(
                    params,
                    cfg,
                    (float(tel.p[i]), float(tel.q[i]), float(tel.r[i])),
                    float(slider.position[j]),
                    float(slider.velocity[j]),
                )
            )
            for i, j in zip(i_imu, i_sl, strict=True)
        ]
    )
    return float(np.max(np.abs(h - h[0])) / h[0])


def summarize_bag(bag: Path | str) -> dict[str, Any]:
    """compare_bag on a co-simulation bag, plus the damper's counters, |y|max and the
    |H| drift; JSON-ready."""
    import numpy as np

    from nutation_sim.report.comparison import compare_bag
    from nutation_sim.suite.telemetry import SLIDER_STATE_TYPE, read_slider_states

    comparison = compare_bag(bag)
    slider = read_slider_states(bag)
    if slider is None:
        raise ParameterError(f"{bag}: no {SLIDER_STATE_TYPE} sample (not a co-simulation bag?)")
    out = comparison.to_dict()
    drift = _momentum_drift(comparison, slider)
    y = slider.position
    result: dict[str, Any] = {
        "bag": str(bag),
        "steps": int(y.size),
        "samples": out["samples"],
        "measured": out["measured"],
        "analytic": out["analytic"],
        "relative_error": out["relative_error"],
        "within_interval": out["within_interval"],
        "momentum_drift": drift,
        "slider": {
            "topic": slider.topic,
            "rejected": slider.rejected,
            "held": slider.held,
            "resets": slider.resets,
            "contacts": int(slider.contact_count[-1]),
            "y_max": float(np.max(np.abs(y))),
        },
        "comparison": out,
    }
    if drift is not None and not math.isfinite(drift):
        result["momentum_drift"] = None
    return result
