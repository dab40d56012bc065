"""The numba candidate's prototype kernels (see :mod:`studies.engine_prototypes`).

Scalar code per run, compiled by numba (``cache=False``: the compile time is what
is measured): the paper model's derivative, a whole run of adaptive
Dormand-Prince steps landing on the output grid with end-stop impacts (bisection
on the dense output, restitution through the paper's rail response, a Zeno chatter
pinned and released at the end of the step where the contact force would pull),
and one Gauss-Newton iteration of the decay fit.
"""

from __future__ import annotations

import math

import numba  # type: ignore[import-not-found]
import numpy as np


@numba.njit(cache=False)  # type: ignore[misc]
def deriv(x: np.ndarray, c: np.ndarray, out: np.ndarray, pinned: bool = False) -> None:
    ix, iy, m, a, k, cc = c[0], c[1], c[3], c[4], c[5], c[6]
    p, q, r, y, yd = x[0], x[1], x[2], x[3], x[4]
    omega = p * (ix - iy) / iy
    out[0] = 0.0
    out[1] = -omega * r
    rd = omega * q + (cc * a * yd + k * a * y) / iy
    out[2] = rd
    out[3] = yd
    out[4] = -(cc / m) * yd + (r * r + p * p - k / m) * y - a * p * q - a * rd
    qx, qy, qz, qw = x[5], x[6], x[7], x[8]
    out[5] = 0.5 * (qw * p + qy * r - qz * q)
    out[6] = 0.5 * (qw * q + qz * p - qx * r)
    out[7] = 0.5 * (qw * r + qx * q - qy * p)
    out[8] = -0.5 * (qx * p + qy * q + qz * r)
    if pinned:  # the contact force along the rail that keeps y'' = 0
        lam = -out[4] / (1.0 / m + a * a / iy)
        out[2] += -a / iy * lam
        out[3] = 0.0
        out[4] = 0.0


@numba.njit(cache=False)  # type: ignore[misc]
def kernel_all(c: np.ndarray, x0: np.ndarray, repeat: int) -> float:
    out = np.empty(9)
    total = 0.0
    for _ in range(repeat):
        for b in range(x0.shape[0]):
            deriv(x0[b], c[b], out)
            total += out[4]
    return total


@numba.njit(cache=False)  # type: ignore[misc]
def step(x, f0, h, c, A, E, ks, xs, rtol, atol, pinned):  # type: ignore[no-untyped-def]
    ks[0, :] = f0
    for i in range(1, 7):
        for j in range(9):
            acc = x[j]
            for s in range(i):
                acc += h * A[i, s] * ks[s, j]
            xs[j] = acc
        deriv(xs, c, ks[i], pinned)
    total = 0.0
    for j in range(9):
        err = 0.0
        for s in range(7):
            err += h * E[s] * ks[s, j]
        scale = atol + rtol * max(abs(x[j]), abs(xs[j]))
        total += (err / scale) ** 2
    return math.sqrt(total / 9.0)


@numba.njit(cache=False)  # type: ignore[misc]
def dense_y(x, ks, P, h, theta):  # type: ignore[no-untyped-def]
    acc = 0.0
    for j in range(4):
        coef = 0.0
        for s in range(7):
            coef += ks[s, 3] * P[s, j]
        acc += coef * theta ** (j + 1)
    return x[3] + h * acc


@numba.njit(cache=False)  # type: ignore[misc]
def integrate_run(c, x0, h0, times, A, E, P, rtol, e, out):  # type: ignore[no-untyped-def]
    x = x0.copy()
    f = np.empty(9)
    deriv(x, c, f)
    ks = np.empty((7, 9))
    xs = np.empty(9)
    h, t, contacts, travel, pinned = h0, 0.0, 0, c[7], False
    out[0, :] = x
    for i in range(1, times.size):
        while t < times[i]:
            remaining = times[i] - t
            hh = min(h, remaining)
            last = hh >= remaining * (1.0 - 1e-12)
            if last:
                hh = remaining
            norm = step(x, f, hh, c, A, E, ks, xs, rtol, 1e-12, pinned)
            if norm > 1.0:
                h = hh * max(0.2, 0.9 * norm**-0.2)
                continue
            if not last or hh >= h:
                h = hh * (10.0 if norm == 0.0 else min(10.0, 0.9 * norm**-0.2))
            if pinned:
                free = np.empty(9)
                deriv(xs, c, free)
                if (1.0 if xs[3] > 0.0 else -1.0) * free[4] <= 0.0:
                    pinned = False  # released (at the step's end in the prototype)
            elif abs(xs[3]) > travel:
                side = 1.0 if xs[3] > 0.0 else -1.0
                lo, hi = 0.0, 1.0
                for _ in range(54):
                    mid = 0.5 * (lo + hi)
                    if side * dense_y(x, ks, P, hh, mid) - travel >= 0.0:
                        hi = mid
                    else:
                        lo = mid
                for j in range(9):
                    acc = 0.0
                    for s in range(7):
                        for p in range(4):
                            acc += ks[s, j] * P[s, p] * hi ** (p + 1)
                    x[j] = x[j] + hh * acc
                x[3] = side * travel
                du_r, du_y = -c[4] / c[1], 1.0 / c[3] + c[4] * c[4] / c[1]
                impulse = -(1.0 + e) * x[4] / du_y
                x[2] += du_r * impulse
                x[4] = -e * x[4]
                t += hi * hh
                contacts += 1
                free = np.empty(9)
                deriv(x, c, free)
                if side * free[4] > 0.0 and 2.0 * abs(x[4]) < 1e-6 * side * free[4]:
                    x[4] = 0.0
                    pinned = True
                deriv(x, c, f, pinned)
                continue
            t = times[i] if last else t + hh
            x[:] = xs
            f[:] = ks[6]
        out[i, :] = x
    return contacts


@numba.njit(cache=False)  # type: ignore[misc]
def integrate_all(c, x0, h0, times, A, E, P, rtol, e):  # type: ignore[no-untyped-def]
    out = np.empty((times.size, 9))
    total = 0
    for b in range(x0.shape[0]):
        total += integrate_run(c[b], x0[b], h0[b], times, A, E, P, rtol, e, out)
    return total


@numba.njit(cache=False)  # type: ignore[misc]
def fit_iteration(theta, tau, z):  # type: ignore[no-untyped-def]
    b_runs, n = tau.shape
    steps = np.empty_like(theta)
    for b in range(b_runs):
        th = theta[b]
        a = np.zeros((10, 10))
        g = np.zeros(10)
        col = np.empty(10, dtype=np.complex128)
        for i in range(n):
            t = tau[b, i]
            e1 = np.exp(complex(th[4], th[5]) * t)
            e2 = np.conj(e1)
            ex = np.exp(complex(th[8], th[9]) * t)
            u = complex(th[0], th[1]) * e1
            v = complex(th[2], th[3]) * e2
            bb = complex(th[6], th[7])
            r = z[b, i] - (u + v + bb * ex)
            col[0], col[1], col[2], col[3] = e1, 1j * e1, e2, 1j * e2
            col[4], col[5] = t * (u + v), 1j * t * (u - v)
            col[6], col[7], col[8], col[9] = ex, 1j * ex, t * ex * bb, 1j * t * ex * bb
            for p in range(10):
                g[p] += col[p].real * r.real + col[p].imag * r.imag
                for q in range(p, 10):
                    a[p, q] += col[p].real * col[q].real + col[p].imag * col[q].imag
        for p in range(10):
            for q in range(p):
                a[p, q] = a[q, p]
        steps[b] = np.linalg.solve(a, g)
    return steps
