"""Many runs of one model integrated together: the state of B runs as (9, B) arrays.

The same equations, step control and discontinuity handling as
:class:`~nutation_sim.core.integrator.simulator.Simulator` driven by
:func:`~nutation_sim.core.integrator.batch.simulate` (the reference), run by run:

* each run has its own step size and error control (the Dormand-Prince 5(4) pair
  of :mod:`~nutation_sim.core.integrator.stepper`, RMS norm scaled by
  atol + rtol max(|x|, |x_new|)); a step is clipped to land exactly on the run's
  next output time or impulse time, and a clipped step leaves the natural step
  size alone, as in the scalar simulator, so both take the same steps;
* every iteration, each unfinished run attempts one step; runs that are sampling,
  taking an impulse or handling an impact are masked out of the step;
* end-stop crossings are located per run on that step's quartic dense output
  (bisection to 1e-16 of the step), the rail velocity reversed with the
  restitution through the model's impulse response, Zeno chatter pinned, and a
  pinned slider released where its contact force would have to pull;
* a run whose step size collapses (or whose state stops being finite) is marked
  failed with the scalar simulator's message, and takes no further steps.

Only elementwise arithmetic is used on the run axis, so a run's result does not
depend on which other runs share its batch. Units as in
:mod:`~nutation_sim.core.models`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from nutation_sim.core.integrator.simulator import _check_vector
from nutation_sim.core.integrator.state import Vector3
from nutation_sim.core.integrator.stepper import _A, _B, _E, _P, MAX_FACTOR, MIN_FACTOR, SAFETY
from nutation_sim.core.params import DamperParameters, Model

__all__ = [
    "ArrayConstants",
    "ArrayResult",
    "check_impulse",
    "initial_step",
    "integrate_runs",
    "momentum_rows",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

# The Dormand-Prince tableau and dense-output matrix: the scalar stepper's own.
#: Bisection halvings of an event's step fraction: 2^-54 < 1e-16.
_BISECTIONS = 54
#: Rejected attempts in a row before a run's step size counts as collapsed.
_MAX_REJECTIONS = 200


@dataclass(frozen=True)
class ArrayConstants:
    """Per-run constants of one model (each field shape (B,), SI units).

    Attributes:
        model: ``'paper'`` or ``'coupled'`` (shared by the batch).
        ix, iy, iz: body moments of inertia [kg m^2] (iz = iy for "paper").
        m: effective slider mass [kg]; a: slider offset [m]; k: stiffness [N/m];
        c: damping [N s/m]; travel: end-stop half-travel [m].
    """

    model: Model
    ix: FloatArray
    iy: FloatArray
    iz: FloatArray
    m: FloatArray
    a: FloatArray
    k: FloatArray
    c: FloatArray
    travel: FloatArray

    def take(self, idx: IntArray) -> ArrayConstants:
        """The constants of runs ``idx``."""
        return ArrayConstants(
            self.model,
            *(getattr(self, n)[idx] for n in ("ix", "iy", "iz", "m", "a", "k", "c", "travel")),
        )


@dataclass
class ArrayResult:
    """What :func:`integrate_runs` returns for B runs sampled at n times.

    Attributes:
        x: states at the output times, (B, 9, n) [rad/s, m, m/s, 1].
        pinned: True where the slider rests pinned on a stop at a sample, (B, n).
        contacts: end-stop impacts per run by the last sample, (B,).
        failure: per run, None or the reason its integration failed.
        steps: accepted steps per run, (B,).
    """

    x: FloatArray
    pinned: BoolArray
    contacts: IntArray
    failure: list[str | None]
    steps: IntArray


def _quaternion_rate(x: FloatArray, out: FloatArray) -> None:
    p, q, r, qx, qy, qz, qw = x[0], x[1], x[2], x[5], x[6], x[7], x[8]
    out[5] = 0.5 * (qw * p + qy * r - qz * q)
    out[6] = 0.5 * (qw * q + qz * p - qx * r)
    out[7] = 0.5 * (qw * r + qx * q - qy * p)
    out[8] = -0.5 * (qx * p + qy * q + qz * r)


def _paper(x: FloatArray, C: ArrayConstants) -> FloatArray:
    """The paper's model (models.paper_derivative), no torque, rows of x."""
    p, q, r, y, yd = x[0], x[1], x[2], x[3], x[4]
    out = np.empty_like(x)
    omega = p * (C.ix - C.iy) / C.iy
    out[0] = 0.0
    out[1] = -omega * r
    rd = omega * q + (C.c * C.a * yd + C.k * C.a * y) / C.iy
    out[2] = rd
    out[3] = yd
    out[4] = -(C.c / C.m) * yd + (r * r + p * p - C.k / C.m) * y - C.a * p * q - C.a * rd
    _quaternion_rate(x, out)
    return out


def _coupled(x: FloatArray, C: ArrayConstants) -> FloatArray:
    """The coupled model (models.coupled_derivative), no torque, rows of x."""
    wx, wy, wz, y, yd = x[0], x[1], x[2], x[3], x[4]
    ix, iy, iz, m, a = C.ix, C.iy, C.iz, C.m, C.a
    u0 = -wz * y
    u1 = wz * a
    u2 = wx * y - wy * a
    b0 = -2.0 * wz * yd + (wy * u2 - wz * u1)
    b1 = wz * u0 - wx * u2
    b2 = 2.0 * wx * yd + (wx * u1 - wy * u0)
    f0 = 0.0 - (iz - iy) * wy * wz - m * (y * b2)
    f1 = 0.0 - (ix - iz) * wz * wx - m * (-a * b2)
    f2 = 0.0 - (iy - ix) * wx * wy - m * (a * b1 - y * b0)
    fr = -C.k * y - C.c * yd - m * b1
    a11 = ix + m * y * y
    a12 = -m * a * y
    a22 = iy + m * a * a
    det = a11 * a22 - a12 * a12
    out = np.empty_like(x)
    out[0] = (a22 * f0 - a12 * f1) / det
    out[1] = (a11 * f1 - a12 * f0) / det
    rd = (f2 - a * fr) / (iz + m * y * y)
    out[2] = rd
    out[3] = yd
    out[4] = fr / m - a * rd
    _quaternion_rate(x, out)
    return out


def _free(x: FloatArray, C: ArrayConstants) -> FloatArray:
    return _paper(x, C) if C.model == "paper" else _coupled(x, C)


def _rail_response(x: FloatArray, C: ArrayConstants) -> tuple[FloatArray, FloatArray]:
    """(dr, dy') per unit rail impulse [N s] (models.rail_impulse_response)."""
    if C.model == "paper":
        return -C.a / C.iy, 1.0 / C.m + C.a * C.a / C.iy
    y = x[3]
    detz = C.m * (C.iz + C.m * y * y)
    return -C.m * C.a / detz, (C.iz + C.m * (C.a * C.a + y * y)) / detz


def _deriv(x: FloatArray, C: ArrayConstants, pinned: BoolArray) -> FloatArray:
    """dx/dt; pinned runs get the contact force along the rail that keeps y'' = 0."""
    d = _free(x, C)
    if pinned.any():
        dr, dyd = _rail_response(x, C)
        lam = -d[4] / dyd
        d[2] = np.where(pinned, d[2] + dr * lam, d[2])
        d[3] = np.where(pinned, 0.0, d[3])
        d[4] = np.where(pinned, 0.0, d[4])
    return d


def _step(
    x: FloatArray,
    f0: FloatArray,
    h: FloatArray,
    C: ArrayConstants,
    pinned: BoolArray,
    rtol: float,
    atol: float,
) -> tuple[FloatArray, FloatArray, list[FloatArray], FloatArray]:
    """One Dormand-Prince step per column (stepper.autonomous_step, elementwise)."""
    ks = [f0]
    tmp = np.empty_like(x)
    for row in _A[1:]:
        xs = np.multiply(ks[0], h * row[0])
        for j in range(1, len(row)):
            xs += np.multiply(ks[j], h * row[j], out=tmp)
        xs += x
        ks.append(_deriv(xs, C, pinned))
    x_new = np.multiply(ks[0], h * _B[0])
    for j in (2, 3, 4, 5):
        x_new += np.multiply(ks[j], h * _B[j], out=tmp)
    x_new += x
    ks.append(_deriv(x_new, C, pinned))
    err = np.multiply(ks[0], h * _E[0])
    for j in (2, 3, 4, 5, 6):
        err += np.multiply(ks[j], h * _E[j], out=tmp)
    scale = np.maximum(np.abs(x), np.abs(x_new), out=tmp)
    scale *= rtol
    scale += atol
    err /= scale
    err *= err
    # Summed row by row: a reduction over the component axis would change its
    # order (pairwise) with the batch's memory layout.
    total = err[0].copy()
    for j in range(1, x.shape[0]):
        total += err[j]
    norm = np.sqrt(total / x.shape[0])
    return x_new, ks[6], ks, norm


def _dense(x: FloatArray, ks: list[FloatArray], h: FloatArray) -> FloatArray:
    """Coefficients of the quartic interpolant, (9, 4, B): x(theta) = x + sum c theta^j."""
    q = np.zeros((x.shape[0], 4, x.shape[1]))
    for i, k in enumerate(ks):
        for j in range(4):
            if _P[i, j] != 0.0:
                q[:, j] = q[:, j] + _P[i, j] * k
    return q * h


def _at(x: FloatArray, q: FloatArray, theta: FloatArray) -> FloatArray:
    """The interpolant at step fractions ``theta`` (B,)."""
    return x + theta * (q[:, 0] + theta * (q[:, 1] + theta * (q[:, 2] + theta * q[:, 3])))


def _normalise(x: FloatArray) -> FloatArray:
    norm = np.sqrt(x[5] ** 2 + x[6] ** 2 + x[7] ** 2 + x[8] ** 2)
    x[5:9] = x[5:9] / norm
    return x


def momentum_rows(x: FloatArray, C: ArrayConstants) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Angular momentum in body axes [N m s] (models._momentum) of states ``x`` whose
    first axis is the state component (any trailing shape broadcasting with C)."""
    p, q, r, y, yd = x[0], x[1], x[2], x[3], x[4]
    v0, v1, v2 = -r * y, yd + r * C.a, p * y - q * C.a
    return (
        C.ix * p + C.m * (y * v2),
        C.iy * q + C.m * (-C.a * v2),
        C.iz * r + C.m * (C.a * v1 - y * v0),
    )


@dataclass
class _Runs:
    """The mutable per-run state of :func:`integrate_runs` (columns are runs)."""

    C: ArrayConstants
    x: FloatArray
    t: FloatArray
    h: FloatArray
    f: FloatArray
    stale: BoolArray
    pinned: IntArray
    contacts: IntArray
    rejections: IntArray
    steps: IntArray
    failed: BoolArray
    failure: list[str | None] = field(default_factory=list)

    def sub(self, idx: IntArray) -> ArrayConstants:
        return self.C.take(idx)


def _stop_impulse(x: FloatArray, C: ArrayConstants, restitution: float) -> None:
    """Impulse along the rail setting y' to -e y', reaction on the body included."""
    dr, dyd = _rail_response(x, C)
    impulse = -(1.0 + restitution) * x[4] / dyd
    x[2] = x[2] + dr * impulse
    x[4] = -restitution * x[4]


def _impact(s: _Runs, idx: IntArray, side: FloatArray, restitution: float, pin_time: float) -> None:
    """Runs ``idx`` sit on stop ``side``: rebound, count, and pin a Zeno chatter."""
    C = s.sub(idx)
    x = s.x[:, idx]
    _stop_impulse(x, C, restitution)
    s.contacts[idx] += 1
    accel = _free(x, C)[4]
    pin = (side * accel > 0.0) & (2.0 * np.abs(x[4]) < pin_time * side * accel)
    x[4] = np.where(pin, 0.0, x[4])
    s.x[:, idx] = x
    s.pinned[idx] = np.where(pin, side, s.pinned[idx]).astype(np.int64)
    s.stale[idx] = True


def _bisect(fun: object, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Per-column bisection of an increasing-through-zero function on [lo, hi]."""
    assert callable(fun)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        above = fun(mid) >= 0.0
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    result: FloatArray = hi
    return result


def _impact_within(
    s: _Runs,
    idx: IntArray,
    ks: list[FloatArray],
    h: FloatArray,
    restitution: float,
    pin_time: float,
) -> None:
    """Steps of runs ``idx`` crossed a stop: move each to its crossing, then impact."""
    C = s.sub(idx)
    x0 = s.x[:, idx]
    q = _dense(x0, ks, h)
    side = np.where(_at(x0, q, np.ones(idx.size))[3] > 0.0, 1.0, -1.0)

    def gap(theta: FloatArray) -> FloatArray:
        g: FloatArray = side * _at(x0, q, theta)[3] - C.travel
        return g

    zero = np.zeros(idx.size)
    theta = np.where(gap(zero) < 0.0, _bisect(gap, zero, np.ones(idx.size)), 0.0)
    x_hit = _at(x0, q, theta)
    x_hit[3] = side * C.travel
    s.x[:, idx] = _normalise(x_hit)
    s.t[idx] = s.t[idx] + theta * h
    s.steps[idx] += 1
    _impact(s, idx, side, restitution, pin_time)


def _release_within(
    s: _Runs, idx: IntArray, ks: list[FloatArray], h: FloatArray, t_new: FloatArray
) -> None:
    """The contact force of pinned runs ``idx`` changed sign in the step: release there."""
    C = s.sub(idx)
    x0 = s.x[:, idx]
    q = _dense(x0, ks, h)
    side = s.pinned[idx].astype(np.float64)

    def pull(theta: FloatArray) -> FloatArray:
        out: FloatArray = -side * _free(_at(x0, q, theta), C)[4]
        return out

    zero = np.zeros(idx.size)
    theta = np.where(pull(zero) >= 0.0, 0.0, _bisect(pull, zero, np.ones(idx.size)))
    x_rel = _at(x0, q, theta)
    x_rel[3] = side * C.travel
    x_rel[4] = 0.0
    s.x[:, idx] = _normalise(x_rel)
    s.t[idx] = np.where(theta >= 1.0, t_new, s.t[idx] + theta * h)
    s.steps[idx] += 1
    s.pinned[idx] = 0
    s.stale[idx] = True


def _refresh(s: _Runs, idx: IntArray, restitution: float, pin_time: float) -> None:
    """Re-evaluate the derivative of runs ``idx`` after a discontinuity; a free slider
    at a stop moving outwards (e.g. after an impulse) takes its impact first."""
    while idx.size:
        C = s.sub(idx)
        x = s.x[:, idx]
        s.f[:, idx] = _deriv(x, C, s.pinned[idx] != 0)
        s.stale[idx] = False
        side = np.where(x[3] > 0.0, 1.0, -1.0)
        pending = (
            (s.pinned[idx] == 0) & (side * x[3] >= C.travel * (1.0 - 1e-12)) & (side * x[4] > 0.0)
        )
        if not pending.any():
            return
        hit = idx[pending]
        s.x[3, hit] = side[pending] * C.travel[pending]
        _impact(s, hit, side[pending], restitution, pin_time)
        idx = hit


def _pin_at_rest(s: _Runs) -> None:
    """A slider starting on a stop and not moving away rests there if pushed into it
    (Simulator._maybe_pin_at_rest)."""
    x, C = s.x, s.C
    at = np.abs(x[3]) >= C.travel * (1.0 - 1e-12)
    if not at.any():
        return
    idx = np.flatnonzero(at)
    side = np.where(x[3, idx] > 0.0, 1.0, -1.0)
    s.x[3, idx] = side * C.travel[idx]
    into = side * s.x[4, idx] >= 0.0
    idx, side = idx[into], side[into]
    if idx.size:
        sub = s.sub(idx)
        xs = s.x[:, idx]
        _stop_impulse(xs, sub, 0.0)
        s.x[:, idx] = xs
        pushed = side * _free(xs, sub)[4] > 0.0
        s.pinned[idx] = np.where(pushed, side, 0.0).astype(np.int64)


def _apply_impulse(s: _Runs, idx: IntArray, impulse: FloatArray) -> None:
    """Angular impulses (3, len(idx)) [N m s, body axes] on runs ``idx``
    (models.angular_impulse_response, then Simulator.apply_impulse's stop rules)."""
    C = s.sub(idx)
    x = s.x[:, idx]
    jx, jy, jz = impulse[0], impulse[1], impulse[2]
    if C.model == "paper":
        dr = jz / C.iy
        dp, dq = jx / C.ix, jy / C.iy
    else:
        y = x[3]
        a11 = C.ix + C.m * y * y
        a12 = -C.m * C.a * y
        a22 = C.iy + C.m * C.a * C.a
        det = a11 * a22 - a12 * a12
        dp = (a22 * jx - a12 * jy) / det
        dq = (a11 * jy - a12 * jx) / det
        dr = jz / (C.iz + C.m * y * y)
    x[0] = x[0] + dp
    x[1] = x[1] + dq
    x[2] = x[2] + dr
    x[4] = x[4] + (-C.a * dr)
    side = s.pinned[idx].astype(np.float64)
    pinned = side != 0.0
    if pinned.any():
        into = pinned & (side * x[4] > 0.0)
        if into.any():
            xs = x[:, into]
            _stop_impulse(xs, C.take(np.flatnonzero(into)), 0.0)
            x[:, into] = xs
        pulling = pinned & (side * _free(x, C)[4] <= 0.0)
        s.pinned[idx] = np.where(pulling, 0, s.pinned[idx])
    s.x[:, idx] = x
    s.stale[idx] = True


def _fail(s: _Runs, idx: IntArray, err: FloatArray) -> None:
    for j, run in enumerate(idx.tolist()):
        s.failed[run] = True
        s.failure[run] = (
            f"{s.C.model} model: step size collapsed at t = {float(s.t[run])!r} s "
            f"(last error norm {float(err[j])!r}); the state is held at its last finite value"
        )


def _reject(s: _Runs, idx: IntArray, hh: FloatArray, err: FloatArray, finite: BoolArray) -> None:
    """Rejected attempts: shrink the step, and fail runs whose step collapsed."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        factor = np.where(finite, np.maximum(MIN_FACTOR, SAFETY * err**-0.2), MIN_FACTOR)
    s.h[idx] = hh * factor
    s.rejections[idx] += 1
    t = s.t[idx]
    collapsed = (s.h[idx] < 1e-14 * np.maximum(1.0, np.abs(t))) | (
        s.rejections[idx] > _MAX_REJECTIONS
    )
    if collapsed.any():
        _fail(s, idx[collapsed], err[collapsed])


def _attempt(
    s: _Runs, target: FloatArray, rtol: float, atol: float
) -> tuple[FloatArray, FloatArray, list[FloatArray], FloatArray, FloatArray, BoolArray]:
    """One step attempt of every run of ``s`` towards its target; rejections handled.

    Returns (x_new, f_new, stages, step, t_new, accepted)."""
    t, h_nat = s.t, s.h
    remaining = target - t
    hh = np.minimum(h_nat, remaining)
    last = hh >= remaining * (1.0 - 1e-12)
    hh = np.where(last, remaining, hh)
    x_new, f_new, ks, err = _step(s.x, s.f, hh, s.C, s.pinned != 0, rtol, atol)
    finite = np.isfinite(err) & np.all(np.isfinite(x_new), axis=0)
    ok = finite & (err <= 1.0)
    with np.errstate(divide="ignore"):
        grow = np.where(err == 0.0, MAX_FACTOR, np.minimum(MAX_FACTOR, SAFETY * err**-0.2))
    natural = ok & (~last | (hh >= h_nat))
    if not ok.all():
        bad = np.flatnonzero(~ok)
        _reject(s, bad, hh[bad], err[bad], finite[bad])
        s.rejections[ok] = 0
    else:
        s.rejections[:] = 0
    s.h = np.where(natural, hh * grow, s.h)
    t_new = np.where(last, target, t + hh)
    return x_new, f_new, ks, hh, t_new, ok


def _advance(
    s: _Runs, target: FloatArray, rtol: float, atol: float, restitution: float, pin_time: float
) -> None:
    """One step attempt of every run of ``s``; accepted steps are taken, or end at a
    stop crossing (impact) or at a release of a pinned slider."""
    x_new, f_new, ks, hh, t_new, ok = _attempt(s, target, rtol, atol)
    side = s.pinned.astype(np.float64)
    pinned = side != 0.0
    release = np.zeros(side.size, dtype=bool)
    if pinned.any():
        release = ok & pinned & (side * _free(x_new, s.C)[4] <= 0.0)
    cross = ok & ~pinned & (np.abs(x_new[3]) > s.C.travel)
    plain = ok & ~release & ~cross
    if plain.all():
        s.x = _normalise(x_new)
        s.f = f_new
        s.t = t_new
        s.steps += 1
        return
    acc = np.flatnonzero(plain)
    s.x[:, acc] = _normalise(x_new[:, acc])
    s.f[:, acc] = f_new[:, acc]
    s.t[acc] = t_new[acc]
    s.steps[acc] += 1
    if release.any():
        sel = np.flatnonzero(release)
        _release_within(s, sel, [k[:, sel] for k in ks], hh[sel], t_new[sel])
    if cross.any():
        sel = np.flatnonzero(cross)
        _impact_within(s, sel, [k[:, sel] for k in ks], hh[sel], restitution, pin_time)


def _targets(
    times: FloatArray, i_out: IntArray, impulse_time: FloatArray, pending: BoolArray
) -> tuple[FloatArray, BoolArray]:
    """Each run's next stop (its next output time, or its impulse time before it) and
    whether that stop is the impulse."""
    t_out = times[np.minimum(i_out, times.size - 1)]
    is_impulse = pending & (impulse_time <= t_out)
    return np.where(is_impulse, impulse_time, t_out), is_impulse


@dataclass
class _Output:
    """Samples of every run (global run index), and the live runs' bookkeeping."""

    x: FloatArray
    pinned: BoolArray
    contacts: IntArray
    steps: IntArray
    failure: list[str | None]
    ids: IntArray
    i_out: IntArray
    impulse_time: FloatArray
    impulse: FloatArray
    pending: BoolArray

    def retire(self, s: _Runs, keep: BoolArray) -> _Runs:
        """Store the final counters of the runs not in ``keep``; the live rest."""
        gone = np.flatnonzero(~keep)
        ids = self.ids[gone]
        self.contacts[ids] = s.contacts[gone]
        self.steps[ids] = s.steps[gone]
        for j, run in zip(gone.tolist(), ids.tolist(), strict=True):
            self.failure[run] = s.failure[j]
        live = np.flatnonzero(keep)
        self.ids = self.ids[live]
        self.i_out = self.i_out[live]
        self.impulse_time = self.impulse_time[live]
        self.impulse = self.impulse[:, live]
        self.pending = self.pending[live]
        return _Runs(
            C=s.C.take(live),
            x=s.x[:, live],
            t=s.t[live],
            h=s.h[live],
            f=s.f[:, live],
            stale=s.stale[live],
            pinned=s.pinned[live],
            contacts=s.contacts[live],
            rejections=s.rejections[live],
            steps=s.steps[live],
            failed=s.failed[live],
            failure=[s.failure[j] for j in live.tolist()],
        )


def integrate_runs(
    C: ArrayConstants,
    x0: FloatArray,
    h0: FloatArray,
    times: FloatArray,
    impulse_time: FloatArray,
    impulse: FloatArray,
    *,
    rtol: float,
    atol: float,
    restitution: float,
    pin_time: float = 1e-6,
) -> ArrayResult:
    """Integrate B runs and sample each at ``times`` (n,) [s, from 0, increasing].

    Args:
        C: the runs' constants; x0: initial states (9, B) with unit quaternions;
        h0: first step sizes (B,) [s] (Simulator's initial step).
        impulse_time: (B,) time [s] of each run's angular impulse (inf: none);
        impulse: (3, B) its body-axis components [N m s] (validated by the caller).
        rtol, atol: local error tolerances [1, state units]; restitution e [1];
        pin_time: a rebound shorter than this pins the slider [s].
    """
    B, n = x0.shape[1], times.size
    s = _Runs(
        C=C,
        x=np.array(x0, dtype=np.float64),
        t=np.zeros(B),
        h=np.array(h0, dtype=np.float64),
        f=np.zeros((9, B)),
        stale=np.ones(B, dtype=bool),
        pinned=np.zeros(B, dtype=np.int64),
        contacts=np.zeros(B, dtype=np.int64),
        rejections=np.zeros(B, dtype=np.int64),
        steps=np.zeros(B, dtype=np.int64),
        failed=np.zeros(B, dtype=bool),
        failure=[None] * B,
    )
    _pin_at_rest(s)
    o = _Output(
        x=np.zeros((B, 9, n)),
        pinned=np.zeros((B, n), dtype=bool),
        contacts=np.zeros(B, dtype=np.int64),
        steps=np.zeros(B, dtype=np.int64),
        failure=[None] * B,
        ids=np.arange(B),
        i_out=np.zeros(B, dtype=np.int64),
        impulse_time=np.asarray(impulse_time, dtype=np.float64),
        impulse=np.asarray(impulse, dtype=np.float64),
        pending=np.isfinite(impulse_time),
    )
    while s.t.size:
        target = _sample_due(s, times, o)
        running = (o.i_out < n) & ~s.failed
        if not running.all():
            s = o.retire(s, running)
            target = target[running]
            if not s.t.size:
                break
        if s.stale.any():
            _refresh(s, np.flatnonzero(s.stale), restitution, pin_time)
        _advance(s, target, rtol, atol, restitution, pin_time)
    return ArrayResult(o.x, o.pinned, o.contacts, o.failure, o.steps)


def _sample_due(s: _Runs, times: FloatArray, o: _Output) -> FloatArray:
    """Apply the impulses and record the samples that runs have reached; returns each
    run's next target time [s]."""
    n = times.size
    while True:
        target, is_impulse = _targets(times, o.i_out, o.impulse_time, o.pending)
        due = (o.i_out < n) & ~s.failed & (s.t >= target)
        if not due.any():
            return target
        kick = np.flatnonzero(due & is_impulse)
        if kick.size:
            _apply_impulse(s, kick, o.impulse[:, kick])
            o.pending[kick] = False
        rec = np.flatnonzero(due & ~is_impulse)
        if rec.size:
            o.x[o.ids[rec], :, o.i_out[rec]] = s.x[:, rec].T
            o.pinned[o.ids[rec], o.i_out[rec]] = s.pinned[rec] != 0
            o.i_out[rec] += 1


def initial_step(spin_rate: float, inertia_ratio: float, k: float, m: float) -> float:
    """The Simulator's first step [s]: 0.02 over the fastest rate of the run."""
    fastest = max(abs(spin_rate) * max(1.0, inertia_ratio), math.sqrt(k / m), 1e-9)
    return 0.02 / fastest


def check_impulse(params: DamperParameters, impulse: object) -> Vector3:
    """An angular impulse [N m s, body axes] as the Simulator accepts it (finite, at
    most 100 Ix p); ParameterError with the Simulator's message otherwise."""
    limit = 100.0 * params.inertia_spin * params.spin_rate
    return _check_vector("angular impulse", impulse, limit, "N m s")  # type: ignore[arg-type]
