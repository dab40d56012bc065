"""The embedded Dormand-Prince 5(4) pair on plain Python floats.

The coefficients are those of scipy's ``RK45``, with its quartic dense output for
event location. Plain lists instead of arrays keep a 9-component step cheap enough
to run at every publish period of a node. Three users share it: the
:class:`~nutation_sim.core.integrator.simulator.Simulator` (an autonomous state,
:func:`autonomous_step`), and the co-simulation's rail effector and rigid body
(time-dependent right-hand sides, :func:`dormand_prince_step`). Step-size control
is the standard one: ``h_new = h * clip(SAFETY * err**-1/5, MIN_FACTOR, MAX_FACTOR)``
on the RMS error norm scaled by atol + rtol |x|.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np

__all__ = [
    "MAX_FACTOR",
    "MIN_FACTOR",
    "SAFETY",
    "RootFinder",
    "StateFn",
    "autonomous_step",
    "dense_output",
    "dormand_prince_step",
    "grow_factor",
    "root_finder",
    "shrink_factor",
]

# The Butcher tableau (nodes _C, coefficients _A, weights _B), the error weights _E
# (5th minus 4th order) and the dense-output matrix _P, as in scipy.integrate.RK45.
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)
_P = np.array(
    [
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)
#: Safety factor on the predicted optimal step [1].
SAFETY = 0.9
#: Smallest factor a rejected step shrinks by in one go [1].
MIN_FACTOR = 0.2
#: Largest factor an accepted step grows by in one go [1].
MAX_FACTOR = 10.0

StateFn = Callable[[float, list[float]], list[float]]
AutonomousFn = Callable[[Sequence[float]], Sequence[float]]
#: A bracketing scalar root finder: ``(f, a, b, xtol=..., rtol=...) -> root``.
RootFinder = Callable[..., float]


def root_finder() -> RootFinder:
    """scipy's Brent root finder (``scipy.optimize.brentq``), for the end-stop
    crossings on a step's dense output. Steppers call this when they are built, so
    that scipy.optimize loads then, never during a real-time step, and never for a
    caller that does not step (an import of the core, a prediction)."""
    from scipy.optimize import brentq

    return cast(RootFinder, brentq)


def grow_factor(norm: float) -> float:
    """The factor to scale the next step by after an accepted one of error ``norm``."""
    return MAX_FACTOR if norm == 0.0 else min(MAX_FACTOR, SAFETY * norm**-0.2)


def shrink_factor(norm: float) -> float:
    """The factor to retry a rejected step with (``norm`` > 1, or not finite)."""
    return MIN_FACTOR if not math.isfinite(norm) else max(MIN_FACTOR, SAFETY * norm**-0.2)


def autonomous_step(
    deriv: AutonomousFn,
    x: Sequence[float],
    f0: Sequence[float],
    h: float,
    rtol: float,
    atol: float,
) -> tuple[list[float], Sequence[float], list[Sequence[float]], float]:
    """One step of x' = deriv(x) from x, f0 = deriv(x), over h [s].

    Returns (x_new, deriv(x_new), the seven stage derivatives for
    :func:`dense_output`, the RMS error norm scaled by atol + rtol max(|x|, |x_new|)).
    """
    # Unrolled on purpose: in CPython, list comprehensions over zip() run much
    # faster than generic loops over the Butcher tableau.
    k1 = f0
    a = _A
    c21 = h * a[1][0]
    k2 = deriv([xj + c21 * d1 for xj, d1 in zip(x, k1, strict=True)])
    c31, c32 = h * a[2][0], h * a[2][1]
    k3 = deriv([xj + c31 * d1 + c32 * d2 for xj, d1, d2 in zip(x, k1, k2, strict=True)])
    c41, c42, c43 = h * a[3][0], h * a[3][1], h * a[3][2]
    k4 = deriv(
        [xj + c41 * d1 + c42 * d2 + c43 * d3 for xj, d1, d2, d3 in zip(x, k1, k2, k3, strict=True)]
    )
    c51, c52, c53, c54 = (h * v for v in a[4])
    k5 = deriv(
        [
            xj + c51 * d1 + c52 * d2 + c53 * d3 + c54 * d4
            for xj, d1, d2, d3, d4 in zip(x, k1, k2, k3, k4, strict=True)
        ]
    )
    c61, c62, c63, c64, c65 = (h * v for v in a[5])
    k6 = deriv(
        [
            xj + c61 * d1 + c62 * d2 + c63 * d3 + c64 * d4 + c65 * d5
            for xj, d1, d2, d3, d4, d5 in zip(x, k1, k2, k3, k4, k5, strict=True)
        ]
    )
    b1, _, b3, b4, b5, b6 = (h * v for v in _B)
    x_new = [
        xj + b1 * d1 + b3 * d3 + b4 * d4 + b5 * d5 + b6 * d6
        for xj, d1, d3, d4, d5, d6 in zip(x, k1, k3, k4, k5, k6, strict=True)
    ]
    k7 = deriv(x_new)
    e1, _, e3, e4, e5, e6, e7 = (h * v for v in _E)
    total = 0.0
    for xj, xn, d1, d3, d4, d5, d6, d7 in zip(x, x_new, k1, k3, k4, k5, k6, k7, strict=True):
        err = e1 * d1 + e3 * d3 + e4 * d4 + e5 * d5 + e6 * d6 + e7 * d7
        scale = atol + rtol * max(abs(xj), abs(xn))
        total += (err / scale) ** 2
    return x_new, k7, [k1, k2, k3, k4, k5, k6, k7], math.sqrt(total / len(x))


def dormand_prince_step(
    f: StateFn, s: float, x: list[float], f0: list[float], h: float
) -> tuple[list[float], list[float], list[list[float]]]:
    """One step of x' = f(s, x) from (s, x) over h with f0 = f(s, x).

    Returns (x_new, error estimate per component, the seven stage derivatives for
    :func:`dense_output`); the caller scales the error to its own norm.
    """
    ks = [f0]
    for i in range(1, 6):
        row = _A[i]
        xi = [xj + h * sum(row[j] * ks[j][n] for j in range(i)) for n, xj in enumerate(x)]
        ks.append(f(s + _C[i] * h, xi))
    x_new = [xj + h * sum(_B[j] * ks[j][n] for j in range(6)) for n, xj in enumerate(x)]
    ks.append(f(s + h, x_new))
    err = [h * sum(_E[j] * ks[j][n] for j in range(7)) for n in range(len(x))]
    return x_new, err, ks


def dense_output(
    x: Sequence[float], ks: Sequence[Sequence[float]], h: float
) -> Callable[[float], list[float]]:
    """The quartic interpolant of a step from x over h with stage derivatives ``ks``:
    a function of theta in [0, 1] (the fraction of the step) returning the state."""
    q = np.asarray(ks).T @ _P  # (n, 4)
    x_arr = np.asarray(x)

    def at(theta: float) -> list[float]:
        powers = np.array([theta, theta**2, theta**3, theta**4])
        out: list[float] = (x_arr + h * (q @ powers)).tolist()
        return out

    return at
