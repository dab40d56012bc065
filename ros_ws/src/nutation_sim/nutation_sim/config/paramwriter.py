"""Writing ROS 2 parameter files (YAML) for the damper simulation, without rclpy.

The writer's counterpart is :mod:`nutation_sim.config.paramfile`: a file written
here reads back with :func:`~nutation_sim.config.paramfile.load_parameters` as the
same :class:`~nutation_sim.core.DamperParameters`, model and initial lateral rate.
The file has one wildcard section (``/**``, every node) and flat dotted names, one
parameter a line, the names the dynamics node declares::

    # comment
    /**:
      ros__parameters:
        model: paper
        spin_rate: 18.85
        inertia.spin: 0.48
        ...
        initial.r: 0.3

Numbers are written with ``repr`` so that they read back bit for bit.
"""

from __future__ import annotations

from pathlib import Path

from nutation_sim.core.params import DamperParameters, Model

__all__ = ["parameter_file_text", "write_parameter_file"]


def parameter_file_text(
    params: DamperParameters,
    model: Model,
    *,
    initial_r: float | None = None,
    comment: str | None = None,
) -> str:
    """The text of a parameter file holding ``params``, ``model`` and ``initial_r``.

    Args:
        params: the physical parameters, written under their ROS names
            (:meth:`DamperParameters.to_dict`; unset optional values are left out).
        model: ``"paper"`` or ``"coupled"``, written as ``model``.
        initial_r: the initial lateral rate r0 [rad/s], written as ``initial.r``;
            left out when None.
        comment: written first, each of its lines behind ``# ``; none when None.

    Returns:
        The YAML text, ending in a newline.
    """
    lines = [] if comment is None else [f"# {line}" for line in comment.splitlines()]
    lines += ["/**:", "  ros__parameters:", f"    model: {model}"]
    for key, value in params.to_dict().items():
        lines.append(f"    {key}: {value}" if isinstance(value, str) else f"    {key}: {value!r}")
    if initial_r is not None:
        lines.append(f"    initial.r: {initial_r!r}")
    return "\n".join(lines) + "\n"


def write_parameter_file(
    path: str | Path,
    params: DamperParameters,
    model: Model,
    *,
    initial_r: float | None = None,
    comment: str | None = None,
) -> Path:
    """Write :func:`parameter_file_text` to ``path`` (UTF-8), creating its folder.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the folder cannot be created or the file cannot be written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        parameter_file_text(params, model, initial_r=initial_r, comment=comment),
        encoding="utf-8",
    )
    return out
