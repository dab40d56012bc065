"""The complex lateral-rate signal the estimators fit, and the nutation frequency.

For an axisymmetric body (Iy = Iz) z = q + i r rotates at the body-frame nutation
frequency Omega = p (Ix - Iy) / Iy: z' = i Omega z. For Iy != Iz the torque-free
motion is an ellipse in (q, r); Euler's equations conserve
Iy (Ix - Iy) q^2 + Iz (Ix - Iz) r^2, so w = sqrt(Iy |Ix - Iy|) q + i sqrt(Iz |Ix - Iz|) r
is circular again and rotates at sign(Ix - Iy) p sqrt((Ix - Iy)(Ix - Iz) / (Iy Iz)).
We divide w by sqrt(Iy |Ix - Iy|), i.e. fit z = q + i k r with
k = sqrt(Iz |Ix - Iz| / (Iy |Ix - Iy|)), so that amplitudes stay in rad/s (the q
semi-axis) and the per-axis noise of the imaginary part is k times that of q.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from nutation_sim.errors import EstimationError, ParameterError

Inertia = tuple[float, float, float]


def check_inertia(inertia: Sequence[float]) -> Inertia:
    """Validate principal moments (Ix, Iy, Iz) [kg m^2] for a spin about x."""
    if len(inertia) != 3:
        raise ParameterError(f"inertia needs three moments (Ix, Iy, Iz), got {len(inertia)}")
    ix, iy, iz = (float(v) for v in inertia)
    if not all(math.isfinite(v) and v > 0.0 for v in (ix, iy, iz)):
        raise ParameterError(f"moments of inertia must be finite and > 0, got {inertia!r}")
    dy, dz = ix - iy, ix - iz
    if dy == 0.0 or dz == 0.0:
        raise ParameterError("Ix equals Iy or Iz: no nutation frequency (no gyroscopic term)")
    if (dy > 0.0) != (dz > 0.0):
        raise ParameterError(
            "x is the intermediate axis: spin about it is unstable, there is no nutation to fit"
        )
    return ix, iy, iz


def axis_ratio(inertia: Sequence[float] | None) -> float:
    """k = sqrt(Iz |Ix - Iz| / (Iy |Ix - Iy|)); 1 when no inertia is given."""
    if inertia is None:
        return 1.0
    ix, iy, iz = check_inertia(inertia)
    return math.sqrt(iz * abs(ix - iz) / (iy * abs(ix - iy)))


def nutation_frequency(spin_rate: float, inertia: Sequence[float]) -> float:
    """Body-frame nutation frequency [rad/s] for spin rate p [rad/s] about x.

    p (Ix - Iy) / Iy for Iy = Iz; in general
    sign(Ix - Iy) p sqrt((Ix - Iy)(Ix - Iz) / (Iy Iz)).
    """
    ix, iy, iz = check_inertia(inertia)
    if not math.isfinite(spin_rate):
        raise ParameterError(f"spin rate must be finite, got {spin_rate!r}")
    mag = math.sqrt((ix - iy) * (ix - iz) / (iy * iz))
    return math.copysign(mag, ix - iy) * spin_rate


def lateral_signal(
    q: ArrayLike, r: ArrayLike, inertia: Sequence[float] | None = None
) -> tuple[np.ndarray, float]:
    """z = q + i k r [rad/s] and k (see the module docstring)."""
    k = axis_ratio(inertia)
    z: np.ndarray = np.asarray(q, dtype=float) + 1j * k * np.asarray(r, dtype=float)
    return z, k


def as_samples(
    t: ArrayLike, q: ArrayLike, r: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate time [s] and rates [rad/s]: 1-D, equal length, finite, strictly increasing."""
    arrays = []
    for name, values in (("t", t), ("q", q), ("r", r)):
        try:
            a = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise EstimationError(f"{name} is not numeric: {exc}") from None
        if a.ndim != 1:
            raise EstimationError(f"{name} must be one-dimensional, got shape {a.shape}")
        arrays.append(a)
    tt, qq, rr = arrays
    if not (tt.size == qq.size == rr.size):
        raise EstimationError(f"t, q and r differ in length ({tt.size}, {qq.size}, {rr.size})")
    bad = ~(np.isfinite(tt) & np.isfinite(qq) & np.isfinite(rr))
    if bad.any():
        first = int(np.argmax(bad))
        raise EstimationError(
            f"{int(bad.sum())} samples are NaN or infinite (the first at index {first})"
        )
    if tt.size > 1:
        steps = np.diff(tt)
        if (steps <= 0.0).any():
            i = int(np.argmax(steps <= 0.0)) + 1
            raise EstimationError(
                f"time is not strictly increasing at index {i} (t = {tt[i]!r} after {tt[i - 1]!r})"
            )
    return tt, qq, rr
