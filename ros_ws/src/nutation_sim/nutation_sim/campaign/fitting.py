"""The decay fit of many campaign runs at once.

For each run this is :func:`nutation_sim.estimation.fit_decay` with the options
the campaign uses (two modes, elliptic, no bias, the noise from the residuals):
the same samples, the same matrix-pencil seed and linear amplitudes, then the
least-squares refinement, the covariance, the consistency refit of the later data
and the detection test, with the refinements and covariances of all the runs
computed on stacked arrays (:func:`~nutation_sim.estimation.batch.refine_stack`,
:func:`~nutation_sim.estimation.batch.stack_statistics`). Records are padded to
the campaign's sample count, so a run's answer does not depend on its batch.

A run the stacked path cannot reproduce exactly (too few samples, a seed window
shorter than the record, a refinement that does not converge within the stacked
iterations, a fit error) is fitted by ``fit_decay`` itself; :data:`FALLBACKS`
counts them in this process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nutation_sim.errors import EstimationError
from nutation_sim.estimation import DecayFit, fit_decay
from nutation_sim.estimation.batch import (
    CONSISTENCY_CHI2,
    METHOD,
    MIN_SAMPLES_PER_MODE,
    extra_modes,
    nutation_params,
    refine,
    refine_stack,
    shifted,
    solution_from,
    stack_statistics,
    start_theta,
)
from nutation_sim.estimation.detection import (
    DEFAULT_FALSE_ALARM,
    detection_statistic,
    detection_threshold,
)
from nutation_sim.estimation.lateral import lateral_signal
from nutation_sim.estimation.result import build_fit

__all__ = ["FALLBACKS", "FitTask", "fit_many"]

MODES = 2
ELLIPTIC = True
CONVERGE_REL_STD = 0.1
#: Runs fitted by fit_decay itself in this process, by reason.
FALLBACKS: dict[str, int] = {}


@dataclass(frozen=True)
class FitTask:
    """One run's record and options: t [s], q, r [rad/s], the first fitted time
    ``start`` [s], ``inertia`` (Ix, Iy, Iz) [kg m^2] or None, ``hint`` the expected
    nutation frequency [rad/s] or None."""

    t: np.ndarray
    q: np.ndarray
    r: np.ndarray
    start: float
    inertia: tuple[float, float, float] | None
    hint: float | None

    def scalar(self) -> DecayFit | EstimationError:
        """fit_decay on this record, or its error."""
        try:
            return fit_decay(
                self.t,
                self.q,
                self.r,
                inertia=self.inertia,
                start=self.start,
                modes=MODES,
                nutation_frequency=self.hint,
            )
        except EstimationError as exc:
            return exc


@dataclass
class _Stack:
    """Padded records (B, N) with their weights, axis ratios and first times."""

    tau: np.ndarray
    z: np.ndarray
    w: np.ndarray
    k: np.ndarray
    t0: np.ndarray
    n: np.ndarray


def _fallback(reason: str) -> None:
    FALLBACKS[reason] = FALLBACKS.get(reason, 0) + 1


def _prepare(task: FitTask) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
    """(t, z, k, theta0) of a run the stacked path reproduces, else None."""
    keep = task.t >= task.start
    tt = task.t[keep]
    if tt.size < MIN_SAMPLES_PER_MODE * MODES:
        return None
    z, k = lateral_signal(task.q[keep], task.r[keep], task.inertia)
    try:
        theta0 = start_theta(tt, z, k, modes=MODES, elliptic=ELLIPTIC, hint=task.hint)
    except (EstimationError, ValueError, np.linalg.LinAlgError):
        return None
    if theta0 is None or not np.all(np.isfinite(theta0)):
        return None
    return tt, z, k, theta0


def _pad(records: Sequence[tuple[np.ndarray, np.ndarray, float]], width: int) -> _Stack:
    """Stack (t, z, k) records into rows of ``width`` samples, weight 0 past each end."""
    b = len(records)
    s = _Stack(
        tau=np.zeros((b, width)),
        z=np.zeros((b, width), dtype=complex),
        w=np.zeros((b, width)),
        k=np.array([rec[2] for rec in records], dtype=float),
        t0=np.array([float(rec[0][0]) for rec in records]),
        n=np.array([rec[0].size for rec in records], dtype=np.int64),
    )
    for i, (t, z, _) in enumerate(records):
        s.tau[i, : t.size] = t - float(t[0])
        s.z[i, : t.size] = z
        s.w[i, : t.size] = 1.0
    return s


@dataclass(frozen=True)
class _Fit:
    """One run's converged fit: theta, alpha and Omega variances, rss, total and
    noise variance, and its record's tau, z and axis ratio."""

    theta: np.ndarray
    alpha_var: float
    omega_var: float
    rss: float
    total: float
    noise_var: float
    tau: np.ndarray
    z: np.ndarray
    k: float


def _converged_fits(s: _Stack, theta0: np.ndarray) -> list[_Fit | None]:
    """Stacked refinement and statistics; None for a run that did not converge."""
    theta, ok = refine_stack(theta0, s.tau, s.z, s.k, s.w, ELLIPTIC)
    out: list[_Fit | None] = [None] * theta.shape[0]
    idx = np.flatnonzero(ok)
    if not idx.size:
        return out
    rss, total, noise_var, cov = stack_statistics(
        theta[idx], s.tau[idx], s.z[idx], s.k[idx], s.w[idx], ELLIPTIC
    )
    ia = nutation_params(ELLIPTIC) - 2
    for j, i in enumerate(idx.tolist()):
        n = int(s.n[i])
        out[i] = _Fit(
            theta=theta[i],
            alpha_var=float(cov[j, ia, ia]),
            omega_var=float(cov[j, ia + 1, ia + 1]),
            rss=float(rss[j]),
            total=float(total[j]),
            noise_var=float(noise_var[j]),
            tau=s.tau[i, :n],
            z=s.z[i, :n],
            k=float(s.k[i]),
        )
    return out


def _amplitude(theta: np.ndarray, tau: float) -> float:
    a = math.hypot(theta[0], theta[1]) + math.hypot(theta[2], theta[3])
    alpha = float(theta[nutation_params(ELLIPTIC) - 2])
    return a * math.exp(min(alpha * tau, 700.0))


def _late_start(fit: _Fit) -> tuple[np.ndarray, int] | None:
    """The consistency refit's start and first sample (estimation.batch._consistency),
    None when the record is too short for it."""
    m_nut = nutation_params(ELLIPTIC)
    omega = float(fit.theta[m_nut - 1])
    period = 2.0 * math.pi / abs(omega) if omega != 0.0 else math.inf
    i0 = int(np.searchsorted(fit.tau, period, side="left"))
    if not math.isfinite(period) or fit.tau.size - i0 < 4 * MIN_SAMPLES_PER_MODE * MODES:
        return None
    tau0 = float(fit.tau[i0])
    start = shifted(fit.theta, tau0, ELLIPTIC, False)
    floor = max(1e-3 * _amplitude(fit.theta, tau0), math.sqrt(fit.noise_var))
    alive = [
        row for row in extra_modes(start, ELLIPTIC, False) if math.hypot(row[0], row[1]) > floor
    ]
    return np.concatenate([start[:m_nut], *alive]), i0


def _late_scalar(fit: _Fit, start: np.ndarray, i0: int) -> tuple[float, float, float, float] | None:
    """The consistency refit by estimation.batch.refine itself: (alpha, omega, their
    variances), None when it fails."""
    tau_late = fit.tau[i0:] - float(fit.tau[i0])
    try:
        theta = refine(start, tau_late, fit.z[i0:], fit.k, ELLIPTIC, False)
        late = solution_from(theta, tau_late, fit.z[i0:], fit.k, None, elliptic=ELLIPTIC)
    except (EstimationError, ValueError, np.linalg.LinAlgError):
        return None
    return late.alpha, late.omega, late.alpha_var, late.omega_var


def _late_fits(fits: Sequence[_Fit], width: int) -> list[tuple[float, float, float, float] | None]:
    """(alpha, omega, alpha_var, omega_var) of each run's consistency refit."""
    out: list[tuple[float, float, float, float] | None] = [None] * len(fits)
    groups: dict[int, list[tuple[int, np.ndarray, int]]] = {}
    for i, fit in enumerate(fits):
        late = _late_start(fit)
        if late is not None:
            groups.setdefault(late[0].size, []).append((i, late[0], late[1]))
    ia = nutation_params(ELLIPTIC) - 2
    for members in groups.values():
        recs = []
        for i, _, i0 in members:
            f = fits[i]
            recs.append((f.tau[i0:], f.z[i0:], f.k))
        s = _pad(recs, width)
        theta, ok = refine_stack(np.stack([m[1] for m in members]), s.tau, s.z, s.k, s.w, ELLIPTIC)
        good = np.flatnonzero(ok)
        if good.size:
            _, _, _, cov = stack_statistics(
                theta[good], s.tau[good], s.z[good], s.k[good], s.w[good], ELLIPTIC
            )
            for j, g in enumerate(good.tolist()):
                th = theta[g]
                out[members[g][0]] = (th[ia], th[ia + 1], cov[j, ia, ia], cov[j, ia + 1, ia + 1])
        for g in np.flatnonzero(~ok).tolist():
            _fallback("consistency refit not converged")
            i, start, i0 = members[g]
            out[i] = _late_scalar(fits[i], start, i0)
    return out


def _consistency(fit: _Fit, late: tuple[float, float, float, float] | None) -> tuple[float, float]:
    """Model-error variances of alpha and Omega (estimation.batch._consistency)."""
    if late is None:
        return 0.0, 0.0
    ia = nutation_params(ELLIPTIC) - 2
    out = []
    for d, v_late, v_all in (
        (late[0] - float(fit.theta[ia]), late[2], fit.alpha_var),
        (late[1] - float(fit.theta[ia + 1]), late[3], fit.omega_var),
    ):
        excess = max(v_late - v_all, 0.0)
        out.append(d * d - excess if d * d > CONSISTENCY_CHI2 * excess else 0.0)
    return out[0], out[1]


def _decay_fit(fit: _Fit, t0: float, late: tuple[float, float, float, float] | None) -> DecayFit:
    """The DecayFit of a converged run (estimation.batch._fit_result, no given noise)."""
    extra = _consistency(fit, late)
    alpha_var, omega_var = fit.alpha_var + extra[0], fit.omega_var + extra[1]
    ia = nutation_params(ELLIPTIC) - 2
    samples = int(fit.tau.size)
    return build_fit(
        method=METHOD,
        alpha=float(fit.theta[ia]),
        alpha_std=math.sqrt(alpha_var) if alpha_var >= 0.0 else math.inf,
        nutation_frequency=float(fit.theta[ia + 1]),
        nutation_frequency_std=math.sqrt(omega_var) if omega_var >= 0.0 else math.inf,
        amplitude=_amplitude(fit.theta, 0.0),
        samples=samples,
        time=t0,
        noise_std=math.sqrt(fit.noise_var),
        detection_statistic=detection_statistic(fit.total, fit.rss, fit.noise_var),
        detection_threshold=detection_threshold(
            samples, false_alarm=DEFAULT_FALSE_ALARM, modes=MODES, elliptic=ELLIPTIC
        ),
        converge_rel_std=CONVERGE_REL_STD,
    )


def fit_many(tasks: Sequence[FitTask], width: int) -> list[DecayFit | EstimationError]:
    """The fit of every task (what :meth:`FitTask.scalar` gives), records padded to
    ``width`` samples (at least the longest record)."""
    out: list[DecayFit | EstimationError | None] = [None] * len(tasks)
    ready: list[int] = []
    recs: list[tuple[np.ndarray, np.ndarray, float]] = []
    starts: list[np.ndarray] = []
    for i, task in enumerate(tasks):
        prep = _prepare(task)
        if prep is None:
            _fallback("not stackable")
            out[i] = task.scalar()
            continue
        ready.append(i)
        recs.append(prep[:3])
        starts.append(prep[3])
    if ready:
        s = _pad(recs, width)
        fits = _converged_fits(s, np.stack(starts))
        good = [j for j, f in enumerate(fits) if f is not None]
        lates = _late_fits([f for f in fits if f is not None], width)
        for j, late in zip(good, lates, strict=True):
            fit = fits[j]
            assert fit is not None
            out[ready[j]] = _decay_fit(fit, float(s.t0[j]), late)
        for j, f in enumerate(fits):
            if f is None:
                _fallback("refinement not converged")
                out[ready[j]] = tasks[ready[j]].scalar()
    result: list[DecayFit | EstimationError] = []
    for item in out:
        assert item is not None
        result.append(item)
    return result
