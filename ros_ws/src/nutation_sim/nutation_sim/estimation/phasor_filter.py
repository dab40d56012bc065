"""The nutation EKF's state, covariance and exact propagation (no rclpy).

The lateral rates z = q + i k r of the nutation mode are modelled as two
counter-rotating phasors with a common pole (``elliptic``) or one phasor,

    w1(t + dt) = exp((alpha + i Omega) dt) w1(t),  w2(t + dt) = exp((alpha - i Omega) dt) w2(t),

optionally plus a constant offset of z and a first-order Gauss-Markov drift of it
(a gyro bias). :class:`PhasorFilter` propagates state and covariance exactly over
any step, so irregular sample times need no special case, and updates them with one
complex sample (Joseph form). :class:`~nutation_sim.estimation.OnlineDecayEstimator`
runs one (and a check filter) after its start-up fit.
"""

from __future__ import annotations

import math

import numpy as np

from nutation_sim.estimation.batch import MAX_EXPONENT, nutation_params

__all__ = ["LOCK_RADIANS", "PhasorFilter"]

#: Largest sigma_alpha T and sigma_Omega T [rad] over a span T for which the phase and
#: log-amplitude the filter predicts stay within its linear range.
LOCK_RADIANS = 0.3


class PhasorFilter:
    """State, covariance and exact propagation of the (elliptic) nutation EKF.

    x = [nutation block (``nutation_params``), then optionally the constant offset
    (Re c, Im c) of z, then optionally the Gauss-Markov drift (Re g, Im g)]; the
    measurement is z = w1 (+ w2) (+ c) (+ g). ``drift`` is (sigma^2 [rad^2/s^2] per
    axis of z, already scaled by (1, k^2), and the correlation time [s]).
    """

    __slots__ = ("H", "P", "drift", "elliptic", "eye", "i_alpha", "n", "sum_q", "t", "x")

    def __init__(
        self,
        x: np.ndarray,
        P: np.ndarray,
        t: float,
        elliptic: bool,
        drift: tuple[np.ndarray, float] | None = None,
    ) -> None:
        self.x, self.P, self.t, self.elliptic = x, P, t, elliptic
        self.drift = drift
        self.eye = np.eye(x.size)
        m_nut = nutation_params(elliptic)
        self.i_alpha = m_nut - 2
        H = np.zeros((2, x.size))
        H[0, 0] = H[1, 1] = 1.0
        if elliptic:
            H[0, 2] = H[1, 3] = 1.0
        for j in range(m_nut, x.size, 2):  # offset and drift add to z
            H[0, j] = H[1, j + 1] = 1.0
        self.H = H
        self.n = 0  # measurement updates
        self.sum_q = 0.0  # sum of nu' S^-1 nu over them

    def linear_over(self, span: float, scale: float) -> bool:
        """Whether sigma_alpha span and sigma_Omega span (covariance times ``scale``)
        are below LOCK_RADIANS: the phase and log-amplitude over ``span`` [s] are then
        within the filter's linear range."""
        ia = self.i_alpha
        worst = max(float(self.P[ia, ia]), float(self.P[ia + 1, ia + 1]))
        return math.sqrt(max(scale * worst, 0.0)) * span < LOCK_RADIANS

    def copy(self, inflate: float) -> PhasorFilter:
        return PhasorFilter(self.x.copy(), self.P * inflate, self.t, self.elliptic, self.drift)

    def predict(self, t: float) -> None:
        """Propagate state and covariance exactly to time t [s]."""
        dt = t - self.t
        if dt == 0.0:
            return
        x = self.x
        ia = self.i_alpha
        e = math.exp(min(x[ia] * dt, MAX_EXPONENT))
        c, s = e * math.cos(x[ia + 1] * dt), e * math.sin(x[ia + 1] * dt)
        ar, ai = c * x[0] - s * x[1], s * x[0] + c * x[1]
        F = self.eye.copy()
        F[0, 0], F[0, 1], F[1, 0], F[1, 1] = c, -s, s, c
        F[0, ia], F[0, ia + 1], F[1, ia], F[1, ia + 1] = dt * ar, -dt * ai, dt * ai, dt * ar
        new = x.copy()
        new[0], new[1] = ar, ai
        if self.elliptic:
            br, bi = c * x[2] + s * x[3], -s * x[2] + c * x[3]
            F[2, 2], F[2, 3], F[3, 2], F[3, 3] = c, s, -s, c
            F[2, ia], F[2, ia + 1], F[3, ia], F[3, ia + 1] = dt * br, dt * bi, dt * bi, -dt * br
            new[2], new[3] = br, bi
        P_new = None
        if self.drift is not None:
            # Exact Gauss-Markov step of the drift states (the last two).
            var, corr = self.drift
            phi = math.exp(-dt / corr)
            F[-2, -2] = F[-1, -1] = phi
            new[-2:] = phi * x[-2:]
            P_new = F @ self.P @ F.T
            P_new[-2:, -2:] += np.diag(var * (1.0 - phi * phi))
        self.x = new
        self.P = F @ self.P @ F.T if P_new is None else P_new
        self.t = t

    def update(self, yr: float, yi: float, R: np.ndarray) -> float | None:
        """Measurement update with y = Re z, Im z; returns nu' S^-1 nu (None: skipped)."""
        x, P, H = self.x, self.P, self.H
        zr, zi = H @ x
        PH = P @ H.T
        S = H @ PH + R
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        if not (det > 0.0 and math.isfinite(det)):
            return None  # numerically degenerate: skip rather than corrupt the state
        Sinv = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
        nu = np.array([yr - zr, yi - zi])
        K = PH @ Sinv
        self.x = x + K @ nu
        # Joseph form: stays symmetric positive definite over long runs.
        A = self.eye - K @ H
        P = A @ P @ A.T + K @ R @ K.T
        self.P = 0.5 * (P + P.T)
        self.n += 1
        chi = float(nu @ Sinv @ nu)
        self.sum_q += chi
        return chi
