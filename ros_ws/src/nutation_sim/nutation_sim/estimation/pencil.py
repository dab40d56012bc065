"""Matrix pencil (Hua and Sarkar, 1990) for sums of damped complex exponentials.

x_n = sum_k b_k lambda_k^n with lambda_k = exp(s_k dt). The (N - L) x (L + 1) Hankel
matrix of the data has rank M (the model order) without noise; its M principal right
singular vectors V span the signal space, and the eigenvalues of pinv(V[:-1]) V[1:]
are the lambda_k. The pencil parameter L ~ N/3 minimises the variance (Hua and
Sarkar find N/3 to N/2 best). Amplitudes follow from a linear least-squares fit of
the Vandermonde matrix. Used here to seed the nonlinear least squares and the EKF.
"""

from __future__ import annotations

import math

import numpy as np

from nutation_sim.errors import EstimationError


def matrix_pencil(
    x: np.ndarray, dt: float, order: int = 1, width: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Poles s_k = alpha_k + i omega_k [1/s] and amplitudes b_k at the first sample.

    ``x`` is uniformly sampled ``dt`` [s] apart. Returns arrays of length ``order``.
    """
    import scipy.linalg  # on first use: its import takes longer than a node start

    n = int(x.size)
    if order < 1:
        raise EstimationError(f"model order must be >= 1, got {order}")
    if n < 3 * order + 2:
        raise EstimationError(f"{n} samples are too few for a pencil of order {order}")
    L = width if width is not None else max(order, n // 3)
    L = min(max(L, order), n - order - 1)
    Y = scipy.linalg.hankel(x[: n - L], x[n - L - 1 :])
    _, _, vh = scipy.linalg.svd(Y, full_matrices=False, check_finite=False)
    # Rows of vh span the rows [1, lambda, ..., lambda^L] of the signal (not conjugated).
    V = vh[:order].T
    lam = scipy.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    lam = np.where(np.abs(lam) < 1e-300, 1e-300, lam)
    vander = lam[np.newaxis, :] ** np.arange(n)[:, np.newaxis]
    b, *_ = np.linalg.lstsq(vander, x, rcond=None)
    s = np.log(lam) / dt
    return s, b


def first_gapfree_stretch(t: np.ndarray, *, min_length: int, gap_factor: float = 1.5) -> slice:
    """The first run of samples whose steps stay below ``gap_factor`` x the median step.

    Falls back to the longest run when the first one is shorter than ``min_length``.
    """
    steps = np.diff(t)
    if steps.size == 0:
        return slice(0, t.size)
    limit = gap_factor * float(np.median(steps))
    breaks = np.flatnonzero(steps > limit) + 1
    edges = np.concatenate(([0], breaks, [t.size]))
    lengths = np.diff(edges)
    first_ok = np.flatnonzero(lengths >= min_length)
    i = int(first_ok[0]) if first_ok.size else int(np.argmax(lengths))
    return slice(int(edges[i]), int(edges[i + 1]))


def seed_poles(
    t: np.ndarray,
    z: np.ndarray,
    *,
    order: int,
    max_points: int = 64,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Pencil seed on the first gap-free stretch of (t, z), block-averaged if long.

    Timestamps inside the stretch are treated as uniform at their mean step (the
    seed only has to land in the basin of the least-squares refinement, which uses
    the exact times). Block averages of k samples keep the poles (the average of a
    geometric sequence is geometric with ratio lambda^k) while shortening the SVD;
    k is kept small enough that the strongest frequency stays below half the
    block Nyquist frequency. Returns (poles [1/s], amplitudes at the stretch's
    first time, that time and the stretch's last time [s]).
    """
    stretch = first_gapfree_stretch(t, min_length=max(3 * order + 2, 12))
    ts, zs = t[stretch], z[stretch]
    n = ts.size
    if n < 3 * order + 2:
        raise EstimationError(
            f"the longest gap-free stretch has {n} samples: too few for a pencil of order {order}"
        )
    dt = float(ts[-1] - ts[0]) / (n - 1)
    k = max(1, math.ceil(n / max_points))
    if k > 1:
        nfft = 1 << (math.ceil(math.log2(min(n, 1 << 16))) + 1)
        spec = np.abs(np.fft.fft(zs[: min(n, 1 << 16)], nfft))
        spec[0] = 0.0  # a constant (gyro bias) is not the rotation to keep unaliased
        omega_peak = abs(2.0 * math.pi * float(np.fft.fftfreq(nfft, dt)[int(np.argmax(spec))]))
        while k > 1 and omega_peak * k * dt > 0.5 * math.pi:
            k = max(1, k // 2)
    m = min(n // k, max_points)
    blocks = zs[: m * k].reshape(m, k).mean(axis=1)
    s, b_blocks = matrix_pencil(blocks, k * dt, order)
    # Undo the block-average gain: mean_j lambda^j over the k samples of a block.
    lam = np.exp(s * dt)
    gain = np.array(
        [np.mean(lam_i ** np.arange(k)) if k > 1 else 1.0 for lam_i in lam], dtype=complex
    )
    gain = np.where(np.abs(gain) < 1e-12, 1.0, gain)
    return s, b_blocks / gain, float(ts[0]), float(ts[-1])
