"""Damper tuning: the omega_n and lambda that damp fastest within the slider's travel.

Given the body (sigma, Iy), the slider (mass, offset a, travel L), the spin p and the
lateral rate r0 to be damped, :func:`tune` minimises the exact t_hat (nutation root
of the model's linearisation) over omega_n/p and lambda subject to
y_max(omega_n, lambda) <= L, where y_max is either

* ``'linear'``: max |y(t)| of the exact linear response to r(0) = r0 (eigen-expansion
  of the model's 4x4 matrix, sampled at 64 points per period of the fastest
  oscillatory root, so under-estimated by at most 1 - cos(pi/64) = 0.12 %), or
* ``'approx'``: the paper's y_max ~ r0 a (p + Omega) / (2 lambda omega_n Omega).

A vectorised grid over the bounds gives the starting point (the best feasible grid
point), then scipy's SLSQP polishes it with the constraint; the polished point is
kept only if it is feasible and no worse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.core.analytic import (
    LN10,
    DynamicGroups,
    damping_times,
    dynamic_groups,
    linear_roots,
    paper_not_applicable,
    state_matrix,
)
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError

__all__ = [
    "AMPLITUDE_METHODS",
    "OBJECTIVES",
    "TuneResult",
    "slowest_times",
    "tune",
    "y_max_linear",
    "y_max_paper",
]

FloatArray = NDArray[np.float64]
AMPLITUDE_METHODS = ("linear", "approx")
OBJECTIVES = ("slowest", "nutation")
_POINTS_PER_PERIOD = 64
_BLOCK = 256
_MAX_BLOCKS = 400


def slowest_times(groups: DynamicGroups) -> FloatArray:
    """ln(10) / (the smallest |Re s| of all four roots) [s]; inf if any root does not decay.

    The time by which every mode, whatever it is called, has decayed to 10 %. Where
    the slider and nutation modes are strongly coupled (near the optimum, at large
    mu) the root nearest i Omega need not be the slowest one, and a t_hat from it
    would promise a faster decay of q and r than the system delivers.
    """
    roots = linear_roots(groups)
    slowest = np.min(-roots.real, axis=-1)
    with np.errstate(divide="ignore"):
        out: FloatArray = np.where(slowest > 0.0, LN10 / slowest, np.inf)
    return out


def y_max_paper(groups: DynamicGroups, initial_r: float) -> FloatArray:
    """The paper's y_max ~ r0 a (p + Omega)/(2 lambda omega_n Omega) [m] over the
    groups' broadcast shape (a = ``groups.slider_offset``); inf where lambda Omega <= 0."""
    p, sigma, _, f, lam, _ = groups.broadcast()
    omega = p * (sigma - 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = (
            abs(initial_r) * groups.slider_offset * (p + omega) / (2.0 * lam * f * p * omega)
        )
    return np.where(lam * omega > 0, out, np.inf)


def y_max_linear(groups: DynamicGroups, initial_r: float, *, chunk: int = 2048) -> FloatArray:
    """max_t |y(t)| [m] of the exact linear response to r(0) = r0, over the groups'
    broadcast shape (a = ``groups.slider_offset``).

    inf where a root does not decay (the slider then runs to its stop). Each point's
    response is sampled until a bound on the remaining response (sum of |residue|
    exp(Re s t)) falls below the maximum found; ``chunk`` points are evaluated at once.
    """
    arrays = groups.broadcast()
    shape = arrays[0].shape
    flat = [a.reshape(-1) for a in arrays]
    out = np.empty(flat[0].size)
    for lo in range(0, out.size, chunk):
        hi = min(lo + chunk, out.size)
        p, sigma, mu, f, lam, kappa = (a[lo:hi] for a in flat)
        part = DynamicGroups(p, sigma, mu, f, lam, kappa, groups.model, groups.slider_offset)
        out[lo:hi] = _y_max_chunk(part, abs(initial_r))
    result: FloatArray = out.reshape(shape)
    return result


def _y_max_chunk(groups: DynamicGroups, r0: float) -> FloatArray:
    """:func:`y_max_linear` for groups of 1-D arrays, r0 >= 0 [rad/s]."""
    A = state_matrix(groups)
    a = groups.slider_offset
    values, vectors = np.linalg.eig(A)
    n = A.shape[0]
    result = np.full(n, np.inf)
    stable = np.all(values.real < 0.0, axis=1)
    x0 = np.zeros((n, 4, 1), dtype=complex)
    x0[:, 1, 0] = r0
    with np.errstate(all="ignore"):
        coeff = np.linalg.solve(vectors, x0)[..., 0]
    d = vectors[:, 2, :] * coeff * a  # residues of y = a eta
    good = stable & np.all(np.isfinite(d), axis=1) & (np.abs(d).sum(axis=1) < 1e6 * a * (r0 + 1))
    freq = np.max(np.abs(values.imag), axis=1)
    fastest = np.max(np.abs(values), axis=1)
    period = 2.0 * np.pi / np.maximum(np.maximum(freq, 0.05 * fastest), 1e-12)
    dt = period / _POINTS_PER_PERIOD
    best = np.zeros(n)
    active = good.copy()
    steps = np.arange(_BLOCK)
    start = np.zeros(n)
    for _ in range(_MAX_BLOCKS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        t = start[idx, None] + dt[idx, None] * steps[None, :]
        y = np.einsum("gk,gtk->gt", d[idx], np.exp(values[idx, None, :] * t[:, :, None])).real
        best[idx] = np.maximum(best[idx], np.max(np.abs(y), axis=1))
        start[idx] = t[:, -1] + dt[idx]
        bound = np.sum(np.abs(d[idx]) * np.exp(values[idx].real * start[idx, None]), axis=1)
        active[idx] = bound > best[idx]
    result[good] = best[good]
    # Points whose eigenvectors are (nearly) defective: step the matrix exponential
    # until the slowest root has decayed by e^-12.
    bad = np.flatnonzero(stable & ~good)
    if bad.size:
        from scipy.linalg import expm

        for i in bad:
            step = float(dt[i])
            slowest = float(np.min(-values[i].real))
            count = min(int(12.0 / (slowest * step)) + 1, 200_000)
            phi = expm(A[i] * step)
            x = np.array([0.0, r0, 0.0, 0.0])
            peak = 0.0
            for _ in range(count):
                x = phi @ x
                peak = max(peak, abs(float(x[2])))
            result[i] = peak * a
    return result


@dataclass(frozen=True)
class TunePoint:
    """One (omega_n/p, lambda) design: its objective time, t_hat and y_max."""

    frequency_ratio: float
    damping_ratio: float
    objective: float
    t_hat: float
    slowest: float
    y_max: float

    def to_dict(self, spin_rate: float) -> dict[str, float | None]:
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "frequency_ratio": self.frequency_ratio,
            "omega_n": self.frequency_ratio * spin_rate,
            "damping_ratio": self.damping_ratio,
            "objective": num(self.objective),
            "t_hat": num(self.t_hat),
            "t_hat_slowest_root": num(self.slowest),
            "y_max": num(self.y_max),
        }


@dataclass(frozen=True)
class TuneResult:
    """The tuned damper.

    Attributes:
        optimum: the constrained optimum; unconstrained: the optimum ignoring the
        travel; travel: L [m]; limit: the y_max allowed [m] (L times 1 - margin);
        amplitude: 'linear' or 'approx'; objective: 'slowest' or 'nutation'; active:
        the travel constraint binds; parameters: the tuned DamperParameters (K, c
        set); model; initial_r [rad/s]; grid: the initial grid; method: how the
        optimum was found; not_applicable: a requested paper-only method that does not
        apply to the body, with why (the method used instead is in ``amplitude``).
    """

    optimum: TunePoint
    unconstrained: TunePoint
    travel: float
    limit: float
    amplitude: str
    objective: str
    active: bool
    parameters: DamperParameters
    model: str
    initial_r: float
    grid: tuple[int, int]
    bounds: tuple[tuple[float, float], tuple[float, float]]
    method: str
    feasible_points: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    not_applicable: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        p = self.parameters.spin_rate
        return {
            "model": self.model,
            "objective": self.objective,
            "amplitude": self.amplitude,
            "not_applicable": dict(self.not_applicable),
            "initial_r": self.initial_r,
            "travel": self.travel,
            "y_max_limit": self.limit,
            "optimum": {
                **self.optimum.to_dict(p),
                "slider_stiffness": self.parameters.slider_stiffness,
                "slider_damping": self.parameters.slider_damping,
            },
            "unconstrained": self.unconstrained.to_dict(p),
            "constraint_active": self.active,
            "travel_used": self.optimum.y_max / self.travel if self.travel else None,
            "grid": list(self.grid),
            "feasible_grid_points": self.feasible_points,
            "bounds": {
                "frequency_ratio": list(self.bounds[0]),
                "damping_ratio": list(self.bounds[1]),
            },
            "method": self.method,
            "parameters": self.parameters.to_dict(),
            "groups": self.parameters.to_groups(),
        }


def _check_tune_inputs(
    initial_r: float,
    amplitude: str,
    objective: str,
    frequency_bounds: tuple[float, float],
    damping_bounds: tuple[float, float],
    margin: float,
    grid: tuple[int, int],
) -> None:
    """Raises ParameterError naming the first bad argument of :func:`tune`."""
    if amplitude not in AMPLITUDE_METHODS:
        raise ParameterError(f"amplitude must be one of {AMPLITUDE_METHODS}, got {amplitude!r}")
    if objective not in OBJECTIVES:
        raise ParameterError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if not (math.isfinite(initial_r) and initial_r != 0.0):
        raise ParameterError("tuning needs the lateral rate to damp: give --initial-r R0 [rad/s]")
    if not 0.0 <= margin < 1.0:
        raise ParameterError(f"margin must be in [0, 1), got {margin!r}")
    for name, (lo, hi) in (
        ("frequency ratio", frequency_bounds),
        ("damping ratio", damping_bounds),
    ):
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise ParameterError(f"{name} bounds must satisfy 0 < LO < HI, got {lo!r}:{hi!r}")
    if min(grid) < 3:
        raise ParameterError(f"the grid needs at least 3 x 3 points, got {grid}")


class _DesignSpace:
    """The objective and the slider amplitude over (omega_n/p, lambda), vectorised,
    for one base design; the grid search, its zooms and the SLSQP polish."""

    def __init__(
        self,
        base: DamperParameters,
        model: str,
        initial_r: float,
        *,
        amplitude: str,
        objective: str,
        bounds: tuple[tuple[float, float], tuple[float, float]],
        limit: float,
    ) -> None:
        self.groups = dynamic_groups(base, model)
        self.p = float(self.groups.spin_rate)
        self.model, self.r0 = model, abs(float(initial_r))
        self.amplitude, self.objective = amplitude, objective
        self.bounds, self.limit = bounds, limit

    def at(self, f: ArrayLike, lam: ArrayLike) -> DynamicGroups:
        """The base design's groups with omega_n/p = ``f`` and lambda = ``lam``."""
        return self.groups.replace(frequency_ratio=f, damping_ratio=lam)

    def t_hat_of(self, f: ArrayLike, lam: ArrayLike) -> FloatArray:
        return damping_times(self.at(f, lam))

    def slowest_of(self, f: ArrayLike, lam: ArrayLike) -> FloatArray:
        return slowest_times(self.at(f, lam))

    def objective_of(self, f: ArrayLike, lam: ArrayLike) -> FloatArray:
        return self.slowest_of(f, lam) if self.objective == "slowest" else self.t_hat_of(f, lam)

    def y_max_of(self, f: ArrayLike, lam: ArrayLike) -> FloatArray:
        if self.amplitude == "approx":
            return y_max_paper(self.at(f, lam), self.r0)
        return y_max_linear(self.at(f, lam), self.r0)

    def point(self, f: float, lam: float) -> TunePoint:
        return TunePoint(
            f,
            lam,
            float(self.objective_of(f, lam)),
            float(self.t_hat_of(f, lam)),
            float(self.slowest_of(f, lam)),
            float(self.y_max_of(f, lam)),
        )

    def best_on(
        self, fs: FloatArray, ls: FloatArray, constrained: bool
    ) -> tuple[TunePoint | None, int, float]:
        """The best grid point (None if none is stable and, when ``constrained``,
        within the travel), the number of feasible points, the smallest y_max [m]."""
        F, L = np.meshgrid(fs, ls, indexing="ij")
        T = self.objective_of(F, L)
        ok = np.isfinite(T)
        smallest = math.inf
        if constrained:
            Y = self.y_max_of(F, L)
            if ok.any():
                smallest = float(np.min(Y[ok]))
            ok &= self.limit >= Y
        if not ok.any():
            return None, 0, smallest
        i, j = np.unravel_index(int(np.argmin(np.where(ok, T, np.inf))), T.shape)
        return self.point(float(fs[i]), float(ls[j])), int(np.count_nonzero(ok)), smallest

    def search(
        self, grid: tuple[int, int], zooms: int, constrained: bool
    ) -> tuple[TunePoint | None, int, float]:
        """A geometric grid over the bounds, then zoomed grids around the best point
        (robust to the kinks where roots cross), all vectorised."""
        (f_min, f_max), (l_min, l_max) = self.bounds
        fs = np.geomspace(f_min, f_max, grid[0])
        ls = np.geomspace(l_min, l_max, grid[1])
        best, count, smallest = self.best_on(fs, ls, constrained)
        if best is None:
            return None, 0, smallest
        step_f = math.log(fs[1] / fs[0])
        step_l = math.log(ls[1] / ls[0])
        for _ in range(zooms):
            f_lo = max(f_min, best.frequency_ratio * math.exp(-2 * step_f))
            f_hi = min(f_max, best.frequency_ratio * math.exp(2 * step_f))
            l_lo = max(l_min, best.damping_ratio * math.exp(-2 * step_l))
            l_hi = min(l_max, best.damping_ratio * math.exp(2 * step_l))
            zf, zl = np.geomspace(f_lo, f_hi, 21), np.geomspace(l_lo, l_hi, 21)
            candidate, _, _ = self.best_on(zf, zl, constrained)
            if candidate is not None and candidate.objective <= best.objective:
                best = candidate
            step_f, step_l = math.log(zf[1] / zf[0]), math.log(zl[1] / zl[0])
        return best, count, smallest

    def polish(self, start: TunePoint) -> TunePoint | None:
        """SLSQP in log coordinates from a grid optimum on the constraint; the result
        if it is feasible and better, else None."""
        scale, limit = start.objective, self.limit

        def fun(z: np.ndarray) -> float:
            value = float(self.objective_of(math.exp(z[0]), math.exp(z[1])))
            return value / scale if math.isfinite(value) else 1e6

        def slack(z: np.ndarray) -> float:
            value = float(self.y_max_of(math.exp(z[0]), math.exp(z[1])))
            return (limit - value) / limit if math.isfinite(value) else -1e6

        from scipy.optimize import minimize

        log_bounds = [(math.log(lo), math.log(hi)) for lo, hi in self.bounds]
        try:
            res = minimize(
                fun,
                np.log([start.frequency_ratio, start.damping_ratio]),
                method="SLSQP",
                bounds=log_bounds,
                constraints=[{"type": "ineq", "fun": slack}],
                options={"ftol": 1e-12, "maxiter": 100, "eps": 1e-7},
            )
        except (ValueError, ArithmeticError):
            return None
        c = self.point(math.exp(float(res.x[0])), math.exp(float(res.x[1])))
        if math.isfinite(c.objective) and c.y_max <= limit * (1.0 + 1e-9):
            return c if c.objective < start.objective else None
        return None


def tune(
    base: DamperParameters,
    model: str,
    initial_r: float,
    *,
    amplitude: str = "linear",
    objective: str = "slowest",
    frequency_bounds: tuple[float, float] = (1.0, 2.0),
    damping_bounds: tuple[float, float] = (0.02, 2.0),
    margin: float = 0.0,
    grid: tuple[int, int] = (61, 61),
    zooms: int = 3,
) -> TuneResult:
    """Minimise the damping time over (omega_n/p, lambda) with y_max <= L (1 - margin).

    ``objective``: 'slowest' (default) minimises ln(10)/|Re| of the slowest root of
    all four, 'nutation' the t_hat of the root nearest i Omega (what ``predict``
    reports; see :func:`slowest_times` for why it can mislead an optimiser).
    ``base`` supplies everything but K and c (its own K and c are ignored).

    Raises:
        ParameterError: a bad argument, or no grid point is stable and within the travel.
    """
    _check_tune_inputs(
        initial_r, amplitude, objective, frequency_bounds, damping_bounds, margin, grid
    )
    base.check_for_model(model)
    amplitude, not_applicable = _applicable_amplitude(base, amplitude)
    limit = base.slider_travel * (1.0 - margin)
    space = _DesignSpace(
        base,
        model,
        initial_r,
        amplitude=amplitude,
        objective=objective,
        bounds=(frequency_bounds, damping_bounds),
        limit=limit,
    )
    free, _, _ = space.search(grid, zooms, False)
    if free is None:
        raise ParameterError(
            "no stable design within the bounds (omega_n/p "
            f"{frequency_bounds[0]:g}..{frequency_bounds[1]:g}, lambda "
            f"{damping_bounds[0]:g}..{damping_bounds[1]:g})"
        )
    grid_best, n_feasible, smallest = space.search(grid, zooms, True)
    if grid_best is None:
        raise ParameterError(
            f"no design within the bounds keeps y_max ({amplitude}) within "
            f"{limit * 1e3:.4g} mm for r0 = {space.r0:g} rad/s: the smallest on the grid is "
            f"{smallest * 1e3:.4g} mm; allow more travel, a larger lambda or a smaller r0"
        )
    best, method = grid_best, "grid + zoom"
    if grid_best.y_max >= 0.98 * limit:
        # On the constraint: polish with SLSQP (log coordinates), keep if better.
        polished = space.polish(grid_best)
        if polished is not None:
            best, method = polished, "grid + zoom + SLSQP"
    m_eff = base.effective_slider_mass
    k = m_eff * (best.frequency_ratio * space.p) ** 2
    tuned = base.replace(
        slider_stiffness=k, slider_damping=2.0 * best.damping_ratio * math.sqrt(k * m_eff)
    )
    return TuneResult(
        optimum=best,
        unconstrained=free,
        travel=base.slider_travel,
        limit=limit,
        amplitude=amplitude,
        objective=objective,
        active=bool(free.y_max > limit and best.y_max >= limit * (1.0 - 1e-2)),
        parameters=tuned,
        model=model,
        initial_r=space.r0,
        grid=(int(grid[0]), int(grid[1])),
        bounds=(frequency_bounds, damping_bounds),
        method=method,
        feasible_points=n_feasible,
        not_applicable=not_applicable,
    )


def _applicable_amplitude(base: DamperParameters, amplitude: str) -> tuple[str, dict[str, str]]:
    """The amplitude method to use, and what did not apply: the paper's approximate
    y_max describes only bodies its model does (Iz = Iy); for any other,
    the exact linear response is used and ``amplitude_approx`` says why."""
    reason = paper_not_applicable(base) if amplitude == "approx" else None
    if reason is None:
        return amplitude, {}
    return "linear", {"amplitude_approx": f"the paper's model does not apply: {reason}"}
