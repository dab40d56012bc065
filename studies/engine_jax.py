"""The JAX + diffrax candidate's prototype kernels (see :mod:`studies.engine_prototypes`).

vmap over runs, jit-compiled: the paper model's derivative, a diffrax Dopri5
solve with a PID step-size controller saved on the output grid and a terminating
end-stop event (diffrax's events end a solve: every impact would restart one, so
the prototype integrates to the first impact or the end), and one Gauss-Newton
iteration of the decay fit (Jacobian by forward-mode differentiation).
"""

from __future__ import annotations

from typing import Any

import diffrax  # type: ignore[import-not-found]
import jax  # type: ignore[import-not-found]
import jax.numpy as jnp  # type: ignore[import-not-found]
import numpy as np


def deriv(t: Any, x: Any, c: Any) -> Any:
    ix, iy, m, a, k, cc = c[0], c[1], c[3], c[4], c[5], c[6]
    p, q, r, y, yd, qx, qy, qz, qw = (x[i] for i in range(9))
    omega = p * (ix - iy) / iy
    rd = omega * q + (cc * a * yd + k * a * y) / iy
    ydd = -(cc / m) * yd + (r * r + p * p - k / m) * y - a * p * q - a * rd
    return jnp.stack(
        [
            0.0 * p,
            -omega * r,
            rd,
            yd,
            ydd,
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q + qz * p - qx * r),
            0.5 * (qw * r + qx * q - qy * p),
            -0.5 * (qx * p + qy * q + qz * r),
        ]
    )


_kernel = jax.jit(jax.vmap(lambda x, c: deriv(0.0, x, c)))


def kernel_all(c: np.ndarray, x0: np.ndarray) -> Any:
    return _kernel(jnp.asarray(x0), jnp.asarray(c)).block_until_ready()


def _solve(x0: Any, c: Any, times: Any, rtol: float) -> Any:
    def at_stop(t: Any, y: Any, args: Any, **kwargs: Any) -> Any:
        return jnp.abs(y[3]) - args[7]

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(deriv),
        diffrax.Dopri5(),
        t0=times[0],
        t1=times[-1],
        dt0=1e-3,
        y0=x0,
        args=c,
        saveat=diffrax.SaveAt(ts=times),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=1e-12),
        event=diffrax.Event(at_stop),
        max_steps=200_000,
    )
    return sol.ys


_solve_all = jax.jit(jax.vmap(_solve, in_axes=(0, 0, None, None)), static_argnums=(3,))


def integrate_to_first_event(c: np.ndarray, x0: np.ndarray, times: np.ndarray, rtol: float) -> Any:
    return _solve_all(jnp.asarray(x0), jnp.asarray(c), jnp.asarray(times), rtol).block_until_ready()


def _residuals(th: Any, tau: Any, z: Any) -> Any:
    e1 = jnp.exp((th[4] + 1j * th[5]) * tau)
    ex = jnp.exp((th[8] + 1j * th[9]) * tau)
    m = (th[0] + 1j * th[1]) * e1 + (th[2] + 1j * th[3]) * jnp.conj(e1) + (th[6] + 1j * th[7]) * ex
    d = z - m
    return jnp.concatenate([d.real, d.imag])


def _gn(th: Any, tau: Any, z: Any) -> Any:
    r = _residuals(th, tau, z)
    jac = jax.jacfwd(_residuals)(th, tau, z)
    return jnp.linalg.solve(jac.T @ jac, -jac.T @ r)


_fit = jax.jit(jax.vmap(_gn))


def fit_iteration(theta: np.ndarray, tau: np.ndarray, z: np.ndarray) -> Any:
    return _fit(jnp.asarray(theta), jnp.asarray(tau), jnp.asarray(z)).block_until_ready()
