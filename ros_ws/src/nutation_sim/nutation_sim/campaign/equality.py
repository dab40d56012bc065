"""Rows of two engines compared: the batch engine against the scalar reference.

:func:`compare_rows` gives the equality table of a campaign: runs compared,
statuses equal, requirement flags equal (runs whose metric lies within the
tolerance of its threshold are counted and listed apart: either flag is right
there), and the worst relative difference of every float column.

Tolerance: 1e-6 relative for every float column, except the damping-time columns
(``t_hat_measured``, ``t_hat_lower``, ``t_hat_upper``) of runs whose decay the
record barely determines (the slider pinned for most of the run, a nutation that
does not decay within it): there the least-squares minimum is flat in alpha and
two solvers (MINPACK's and the stacked one) stop at points a hair apart along it.
Those columns are compared on the decay rate ln(10)/t_hat, within
:data:`SIGMA_TOL` of the fit's own standard deviation of alpha (from the
reference row's 95 % interval), or, for rates below :data:`SLOW_RATE` (t_hat
above 2.3e4 s, a thousand times any campaign's duration), within
:data:`RATE_TOL` absolute (1e-13 1/s measured). Such runs are listed in
``tolerated``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from nutation_sim.campaign.runner import METRIC_COLUMNS
from nutation_sim.campaign.spec import CampaignSpec

__all__ = ["Equality", "compare_rows"]

#: Relative tolerance of the float columns [1].
REL_TOL = 1e-6
#: Decay rate [1/s] below which the t_hat columns are compared on the rate.
SLOW_RATE = 1e-4
#: Absolute tolerance on the decay rate of such runs [1/s].
RATE_TOL = 1e-10
#: Fraction of the fit's standard deviation of alpha within which the t_hat columns
#: of a poorly determined run agree [1].
SIGMA_TOL = 1e-4
T_HAT_COLUMNS = ("t_hat_measured", "t_hat_lower", "t_hat_upper")
Z95 = 1.959963984540054


@dataclass
class Equality:
    """The equality table of one campaign (see the module docstring).

    Attributes:
        runs: rows compared; statuses_equal: rows with the same status and reason;
        flags_equal: rows with every pass_* flag equal; near_threshold: runs whose
        metric lies within the tolerance of a threshold (their flags may differ);
        near_flag_differs: those of them whose flags differ; worst: per float
        column, (worst relative difference [1], run); tolerated: (run, column)
        beyond 1e-6 relative but within the column's stated tolerance;
        other_differences: (run, column) of any other column (counts, fit status)
        that differs; beyond: (run, column) beyond every tolerance.
    """

    runs: int = 0
    statuses_equal: int = 0
    flags_equal: int = 0
    near_threshold: list[int] = field(default_factory=list)
    near_flag_differs: list[int] = field(default_factory=list)
    worst: dict[str, tuple[float, int]] = field(default_factory=dict)
    tolerated: list[tuple[int, str]] = field(default_factory=list)
    other_differences: list[tuple[int, str]] = field(default_factory=list)
    beyond: list[tuple[int, str]] = field(default_factory=list)

    def worst_relative(self) -> float:
        """The largest relative difference over all float columns [1]."""
        return max((w for w, _ in self.worst.values()), default=0.0)

    def ok(self) -> bool:
        """Same statuses, same flags off the thresholds, floats within tolerance."""
        return (
            self.statuses_equal == self.runs
            and self.flags_equal + len(self.near_flag_differs) == self.runs
            and not self.other_differences
            and not self.beyond
        )


def _relative(a: float | None, b: float | None) -> float:
    if a is None or b is None:
        return 0.0 if a is b else math.inf
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


def _rate_close(ref: dict[str, Any], a: float | None, b: float | None) -> bool:
    """Two damping times [s] whose decay rates agree within the stated tolerance."""
    if a is None or b is None or a <= 0.0 or b <= 0.0:
        return False
    ln10 = math.log(10.0)
    ra, rb = ln10 / a, ln10 / b
    if max(ra, rb) < SLOW_RATE:
        return abs(ra - rb) <= RATE_TOL
    t_hat, lower = ref.get("t_hat_measured"), ref.get("t_hat_lower")
    if t_hat is None or lower is None or not 0.0 < lower < t_hat:
        return False
    sigma = (ln10 / float(lower) - ln10 / float(t_hat)) / Z95
    return abs(ra - rb) <= SIGMA_TOL * sigma


def _near(row: dict[str, Any], spec: CampaignSpec, travel: float, rel: float) -> bool:
    """A metric of ``row`` within ``rel`` of its requirement's threshold."""
    req = spec.requirements
    pairs = []
    if req.t_hat_max is not None:
        pairs.append((row.get("t_hat_measured"), req.t_hat_max))
    if req.nutation_angle_max is not None:
        pairs.append((row.get("nutation_angle_at"), req.nutation_angle_max))
    if req.travel_margin is not None:
        pairs.append((row.get("y_max"), travel - req.travel_margin))
    return any(v is not None and abs(v - limit) <= rel * abs(limit) for v, limit in pairs)


def compare_rows(
    reference: Sequence[dict[str, Any]],
    rows: Sequence[dict[str, Any]],
    spec: CampaignSpec,
    rel: float = REL_TOL,
) -> Equality:
    """The equality table of ``rows`` against the ``reference`` rows (same runs)."""
    out = Equality()
    floats = (*METRIC_COLUMNS, *spec.dispersed)
    flags = [f"pass_{n}" for n in spec.requirements.names()] + ["pass"]
    for ref, row in zip(reference, rows, strict=True):
        run = int(ref["run"])
        out.runs += 1
        if (ref["status"], ref["reason"]) == (row["status"], row["reason"]):
            out.statuses_equal += 1
        travel = ref.get("slider.travel") or spec.nominal_travel
        if _near(ref, spec, float(travel), rel) or _near(row, spec, float(travel), rel):
            out.near_threshold.append(run)
        if all(ref.get(f) == row.get(f) for f in flags):
            out.flags_equal += 1
        elif run in out.near_threshold:
            out.near_flag_differs.append(run)
        for name in floats:
            a, b = ref.get(name), row.get(name)
            if isinstance(a, str) or isinstance(b, str):
                continue
            d = _relative(a, b)
            if d > out.worst.get(name, (-1.0, run))[0]:
                out.worst[name] = (d, run)
            if d > rel:
                slow = name in T_HAT_COLUMNS and _rate_close(ref, a, b)
                (out.tolerated if slow else out.beyond).append((run, name))
        for name in ("contacts", "fit_status"):
            if ref.get(name) != row.get(name):
                out.other_differences.append((run, name))
    return out
