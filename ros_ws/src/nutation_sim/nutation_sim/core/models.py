"""Equations of motion of the spinning body with its sliding mass-spring damper.

Two models share one state layout, all SI::

    x = [p, q, r, y, y_dot, qx, qy, qz, qw]

p, q, r body rates about x, y, z [rad/s]; y, y_dot slider displacement along body y
[m] and its rate [m/s]; (qx, qy, qz, qw) the attitude quaternion, body frame to
inertial frame, scalar last as in geometry_msgs and scipy [1]. Every right-hand side
has the form ``rhs(t, x, params, torque)`` with ``torque`` the external torque on the
body in body axes [N m].

``"paper"``
    The four equations of Wadleigh, Galloway and Mathur exactly as published (r^2
    term kept), with r' substituted into the slider equation and the external
    torque added to the Euler equations (p' = Nx/Ix, q' = -Omega r + Ny/Iy,
    r' = Omega q + (c a y' + K a y + Nz)/Iy), Omega = p (Ix - Iy)/Iy from the
    current p. The slider's reactions other than spring and friction are left out,
    as in the paper, so *nothing but p is conserved*: with c = 0 neither the energy
    nor |H| of :func:`energy` / :func:`angular_momentum_body` (the body-plus-point-
    mass expressions the paper's Lagrangian uses) is exactly constant; they drift at
    order mu.
``"coupled"``
    Body plus point mass on a rail from first principles (docs/models.md): with
    rho = a i + y j, v = rho' + w x rho, H = I w + m rho x v, and
    I w' + w x I w + m rho x a_P = N,  m a_P . j = -K y - c y',
    a_P = y'' j + 2 w x rho' + w' x rho + w x (w x rho). Linear in (w', y''): the
    mass matrix is block diagonal in (p', q') and (r', y'') because rho x j = a k,
    and is solved in closed form. Free-floating uses the reduced mass. Conserves
    |H| (inertial) without torque, and E exactly when c = 0; dE/dt = -c y'^2 + N.w.

The inner functions work on plain floats: at a 1 kHz node rate, numpy's per-call
overhead on 9-element arrays costs more than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.core.params import DamperParameters, Model, check_model
from nutation_sim.errors import ParameterError

__all__ = [
    "STATE_NAMES",
    "STATE_SIZE",
    "ModelConstants",
    "angular_momentum_body",
    "coupled_derivative",
    "coupled_forcing",
    "coupled_mass_matrix",
    "coupled_rhs",
    "derivative_kernel",
    "energy",
    "get_rhs",
    "model_constants",
    "nutation_angle",
    "paper_derivative",
    "paper_rhs",
    "rail_impulse_response",
]

STATE_NAMES = ("p", "q", "r", "y", "y_dot", "qx", "qy", "qz", "qw")
STATE_SIZE = 9

FloatVec = NDArray[np.float64]
Derivative = tuple[float, float, float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class ModelConstants:
    """The numbers a right-hand side needs, unpacked once from DamperParameters.

    Attributes:
        model: ``'paper'`` or ``'coupled'``.
        ix, iy, iz: body principal moments of inertia [kg m^2] (iz = iy for "paper").
        m: effective slider mass (reduced mass when free-floating) [kg].
        a: slider offset along x [m].
        k: spring constant [N/m].
        c: damping coefficient [N s/m].
        travel: end-stop half-travel L [m].
    """

    model: Model
    ix: float
    iy: float
    iz: float
    m: float
    a: float
    k: float
    c: float
    travel: float


ParamsLike = DamperParameters | ModelConstants


def model_constants(params: ParamsLike, model: str | None = None) -> ModelConstants:
    """Unpack ``params`` for ``model``, checking that the model accepts them.

    ``model`` defaults to the model of ``params`` when it already is a
    :class:`ModelConstants`, else to ``'paper'``.
    """
    if isinstance(params, ModelConstants):
        if model is not None and model != params.model:
            return model_constants_from(params, check_model(model))
        return params
    checked = params.check_for_model("paper" if model is None else model)
    return ModelConstants(
        model=checked,
        ix=params.inertia_spin,
        iy=params.inertia_transverse,
        iz=params.inertia_transverse if checked == "paper" else params.iz,
        m=params.effective_slider_mass,
        a=params.slider_offset,
        k=params.slider_stiffness,
        c=params.slider_damping,
        travel=params.slider_travel,
    )


def model_constants_from(constants: ModelConstants, model: Model) -> ModelConstants:
    """The same constants relabelled for another model (iz forced to iy for "paper")."""
    if model == "paper" and constants.iz != constants.iy:
        raise ParameterError("the paper's model assumes Iz = Iy")
    return ModelConstants(
        model=model,
        ix=constants.ix,
        iy=constants.iy,
        iz=constants.iz,
        m=constants.m,
        a=constants.a,
        k=constants.k,
        c=constants.c,
        travel=constants.travel,
    )


# ---------------------------------------------------------------------------------
# Plain-float kernels (used by the integrator directly)


def _quaternion_rate(
    p: float, q: float, r: float, qx: float, qy: float, qz: float, qw: float
) -> tuple[float, float, float, float]:
    # d(quat)/dt = 1/2 quat (x) (w, 0) for a body->inertial quaternion, w in body axes.
    return (
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q + qz * p - qx * r),
        0.5 * (qw * r + qx * q - qy * p),
        -0.5 * (qx * p + qy * q + qz * r),
    )


def paper_derivative(
    x: Sequence[float], C: ModelConstants, nx: float, ny: float, nz: float
) -> Derivative:
    """The paper's model on plain floats: returns dx/dt for state ``x``."""
    p, q, r, y, yd, qx, qy, qz, qw = x
    ix, iy, m, a, k, c = C.ix, C.iy, C.m, C.a, C.k, C.c
    omega = p * (ix - iy) / iy
    pd = nx / ix
    qd = -omega * r + ny / iy
    # N_z = 2 lambda omega_n m a y' + K a y = c a y' + K a y (paper), plus the external torque.
    rd = omega * q + (c * a * yd + k * a * y + nz) / iy
    # y'' + 2 lambda omega_n y' - (r^2 + p^2 - omega_n^2) y + a p q + a r' = 0.
    ydd = -(c / m) * yd + (r * r + p * p - k / m) * y - a * p * q - a * rd
    dqx, dqy, dqz, dqw = _quaternion_rate(p, q, r, qx, qy, qz, qw)
    return (pd, qd, rd, yd, ydd, dqx, dqy, dqz, dqw)


def _coupled_parts(
    x: Sequence[float], C: ModelConstants, nx: float, ny: float, nz: float
) -> tuple[float, float, float, float]:
    """Generalised forces (f_x, f_y, f_z, f_rail) of the coupled model at state x."""
    wx, wy, wz, y, yd = x[0], x[1], x[2], x[3], x[4]
    ix, iy, iz, m, a, k, c = C.ix, C.iy, C.iz, C.m, C.a, C.k, C.c
    # u = w x rho with rho = (a, y, 0)
    u0 = -wz * y
    u1 = wz * a
    u2 = wx * y - wy * a
    # b = 2 w x rho' + w x (w x rho), rho' = (0, y', 0): the part of a_P without w', y''.
    b0 = -2.0 * wz * yd + (wy * u2 - wz * u1)
    b1 = wz * u0 - wx * u2
    b2 = 2.0 * wx * yd + (wx * u1 - wy * u0)
    # f = N - w x I w - m rho x b
    f0 = nx - (iz - iy) * wy * wz - m * (y * b2)
    f1 = ny - (ix - iz) * wz * wx - m * (-a * b2)
    f2 = nz - (iy - ix) * wx * wy - m * (a * b1 - y * b0)
    fr = -k * y - c * yd - m * b1
    return f0, f1, f2, fr


def coupled_derivative(
    x: Sequence[float], C: ModelConstants, nx: float, ny: float, nz: float
) -> Derivative:
    """The coupled model on plain floats: returns dx/dt for state ``x``."""
    p, q, r, y, yd, qx, qy, qz, qw = x
    ix, iy, iz, m, a = C.ix, C.iy, C.iz, C.m, C.a
    f0, f1, f2, fr = _coupled_parts(x, C, nx, ny, nz)
    # (p', q') block: [[Ix + m y^2, -m a y], [-m a y, Iy + m a^2]]
    a11 = ix + m * y * y
    a12 = -m * a * y
    a22 = iy + m * a * a
    det = a11 * a22 - a12 * a12
    pd = (a22 * f0 - a12 * f1) / det
    qd = (a11 * f1 - a12 * f0) / det
    # (r', y'') block: [[Iz + m (a^2 + y^2), m a], [m a, m]], determinant m (Iz + m y^2).
    rd = (f2 - a * fr) / (iz + m * y * y)
    ydd = fr / m - a * rd
    dqx, dqy, dqz, dqw = _quaternion_rate(p, q, r, qx, qy, qz, qw)
    return (pd, qd, rd, yd, ydd, dqx, dqy, dqz, dqw)


DerivativeKernel = Callable[[Sequence[float], ModelConstants, float, float, float], Derivative]


def derivative_kernel(model: str) -> DerivativeKernel:
    """The plain-float kernel ``f(x, constants, nx, ny, nz)`` of ``model``."""
    return paper_derivative if check_model(model) == "paper" else coupled_derivative


def rail_impulse_response(
    x: Sequence[float], C: ModelConstants
) -> tuple[float, float, float, float]:
    """Change of (p, q, r, y_dot) per unit impulse P [N s] on the slider along +y.

    The reaction acts on the body through the rail. Used for end-stop impacts and,
    per unit force, for the contact force that pins the slider against a stop.
    "paper": the reaction enters the body equations as the spring force does
    (moment -a P about z): dr = -a P/Iy, dy' = P (1/m + a^2/Iy). "coupled": the
    model's mass matrix, M [dw; dy'] = [0, 0, 0, P].
    """
    m, a, y = C.m, C.a, x[3]
    if C.model == "paper":
        return (0.0, 0.0, -a / C.iy, 1.0 / m + a * a / C.iy)
    # Solve the (r, y') block with right-hand side (0, 1); the (p, q) block gets nothing.
    detz = m * (C.iz + m * y * y)
    dr = -m * a / detz
    dyd = (C.iz + m * (a * a + y * y)) / detz
    return (0.0, 0.0, dr, dyd)


def angular_impulse_response(
    x: Sequence[float], C: ModelConstants, impulse: Sequence[float]
) -> tuple[float, float, float, float]:
    """Change of (p, q, r, y_dot) for an angular impulse on the body [N m s, body axes].

    "paper": the model's inertia, I dw = J with Iz = Iy; the slider equation's -a r'
    term integrated over the impulse gives dy' = -a dr (the slider stays put in
    inertial space while the rail turns under it). "coupled": M [dw; dy'] = [J; 0].
    """
    jx, jy, jz = impulse
    if C.model == "paper":
        dr = jz / C.iy
        return (jx / C.ix, jy / C.iy, dr, -C.a * dr)
    m, a, y = C.m, C.a, x[3]
    a11 = C.ix + m * y * y
    a12 = -m * a * y
    a22 = C.iy + m * a * a
    det = a11 * a22 - a12 * a12
    dp = (a22 * jx - a12 * jy) / det
    dq = (a11 * jy - a12 * jx) / det
    dr = jz / (C.iz + m * y * y)
    return (dp, dq, dr, -a * dr)


def _energy(x: Sequence[float], C: ModelConstants) -> float:
    p, q, r, y, yd = x[0], x[1], x[2], x[3], x[4]
    a = C.a
    v0, v1, v2 = -r * y, yd + r * a, p * y - q * a
    return 0.5 * (
        C.ix * p * p
        + C.iy * q * q
        + C.iz * r * r
        + C.m * (v0 * v0 + v1 * v1 + v2 * v2)
        + C.k * y * y
    )


def _momentum(x: Sequence[float], C: ModelConstants) -> tuple[float, float, float]:
    p, q, r, y, yd = x[0], x[1], x[2], x[3], x[4]
    a, m = C.a, C.m
    v0, v1, v2 = -r * y, yd + r * a, p * y - q * a
    return (
        C.ix * p + m * (y * v2),
        C.iy * q + m * (-a * v2),
        C.iz * r + m * (a * v1 - y * v0),
    )


# ---------------------------------------------------------------------------------
# Array-level public API


def _state(x: ArrayLike) -> FloatVec:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (STATE_SIZE,):
        raise ParameterError(f"state must have {STATE_SIZE} components {STATE_NAMES}")
    return arr


def _torque(torque: ArrayLike | None) -> tuple[float, float, float]:
    if torque is None:
        return (0.0, 0.0, 0.0)
    t = np.asarray(torque, dtype=np.float64).reshape(-1)
    if t.shape != (3,):
        raise ParameterError(f"torque must be a 3-vector [N m], got shape {t.shape}")
    return (float(t[0]), float(t[1]), float(t[2]))


def paper_rhs(
    t: float, x: ArrayLike, params: ParamsLike, torque: ArrayLike | None = None
) -> FloatVec:
    """dx/dt of the paper's model at time ``t`` [s] (unused: autonomous).

    Args:
        t: time [s].
        x: state [p, q, r, y, y_dot, qx, qy, qz, qw] (rad/s, m, m/s, 1).
        params: DamperParameters or ModelConstants.
        torque: external torque on the body, body axes [N m]; default none.

    Returns:
        dx/dt in the same layout [rad/s^2, m/s, m/s^2, 1/s].
    """
    C = model_constants(params, "paper")
    nx, ny, nz = _torque(torque)
    return np.array(paper_derivative(_state(x).tolist(), C, nx, ny, nz))


def coupled_rhs(
    t: float, x: ArrayLike, params: ParamsLike, torque: ArrayLike | None = None
) -> FloatVec:
    """dx/dt of the coupled body-plus-point-mass model; arguments as :func:`paper_rhs`."""
    C = model_constants(params, "coupled")
    nx, ny, nz = _torque(torque)
    return np.array(coupled_derivative(_state(x).tolist(), C, nx, ny, nz))


def get_rhs(model: str) -> Callable[[float, ArrayLike, ParamsLike, ArrayLike | None], FloatVec]:
    """The array-level right-hand side of ``model``."""
    return paper_rhs if check_model(model) == "paper" else coupled_rhs


def coupled_mass_matrix(x: ArrayLike, params: ParamsLike) -> NDArray[np.float64]:
    """Mass matrix M of the coupled model, M [w'; y''] = forcing (4x4) [kg m^2, kg m, kg].

    Built from the vector form [[I + m (|rho|^2 1 - rho rho^T), m rho x j],
    [m (rho x j)^T, m]], independently of the closed-form solve in the rhs.
    """
    C = model_constants(params, "coupled")
    s = _state(x)
    rho = np.array([C.a, s[3], 0.0])
    inertia = np.diag([C.ix, C.iy, C.iz]) + C.m * (rho @ rho * np.eye(3) - np.outer(rho, rho))
    coupling = C.m * np.cross(rho, [0.0, 1.0, 0.0])
    M = np.zeros((4, 4))
    M[:3, :3] = inertia
    M[:3, 3] = coupling
    M[3, :3] = coupling
    M[3, 3] = C.m
    return M


def coupled_forcing(
    x: ArrayLike, params: ParamsLike, torque: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Generalised forces of the coupled model, the right-hand side of M [w'; y''] = f.

    f = [N - w x I w - m rho x b;  -K y - c y' - m b . j] with
    b = 2 w x rho' + w x (w x rho) [N m, N m, N m, N], in vector form.
    """
    C = model_constants(params, "coupled")
    s = _state(x)
    w = s[:3]
    rho = np.array([C.a, s[3], 0.0])
    rho_dot = np.array([0.0, s[4], 0.0])
    inertia = np.diag([C.ix, C.iy, C.iz])
    b = 2.0 * np.cross(w, rho_dot) + np.cross(w, np.cross(w, rho))
    f = np.empty(4)
    f[:3] = np.asarray(_torque(torque)) - np.cross(w, inertia @ w) - C.m * np.cross(rho, b)
    f[3] = -C.k * s[3] - C.c * s[4] - C.m * b[1]
    return f


def energy(x: ArrayLike, params: ParamsLike, model: str | None = None) -> float:
    """Kinetic plus spring energy T + V of body and slider [J].

    T = 1/2 w.I w + 1/2 m |rho' + w x rho|^2, V = 1/2 K y^2 (m the effective mass).
    Exactly conserved by "coupled" with c = 0 and no torque; see the module
    docstring for "paper".
    """
    C = model_constants(params, model)
    return _energy(_state(x).tolist(), C)


def angular_momentum_body(
    x: ArrayLike, params: ParamsLike, model: str | None = None
) -> NDArray[np.float64]:
    """Angular momentum about the pivot (or system centre of mass), body axes [N m s].

    H = I w + m rho x (rho' + w x rho), rho = a i + y j.
    """
    C = model_constants(params, model)
    return np.array(_momentum(_state(x).tolist(), C))


def nutation_angle(x: ArrayLike, params: ParamsLike, model: str | None = None) -> float:
    """Angle between the body x axis and the angular momentum H [rad]."""
    h0, h1, h2 = _momentum(_state(x).tolist(), model_constants(params, model))
    return math.atan2(math.hypot(h1, h2), h0)
