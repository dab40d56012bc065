"""The Basilisk hub alone (hosts.basilisk.hub.BasiliskHub): stepping, wrench, readings."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
from basilisk_support import require_basilisk

from nutation_sim.core.attitude import rotate
from nutation_sim.core.params import DamperParameters
from nutation_sim.errors import ParameterError
from nutation_sim.hosts.basilisk import (
    BasiliskHub,
    HubSpec,
    mrp_to_quaternion,
    quaternion_to_mrp,
)

INERTIA = (0.48, 0.4, 0.44)
MASS = 12.0


@pytest.fixture(autouse=True)
def _basilisk() -> None:
    require_basilisk()


def hub(omega: tuple[float, float, float] = (18.85, 0.0, 0.3), step: float = 1e-3) -> BasiliskHub:
    return BasiliskHub(HubSpec(mass=MASS, inertia=INERTIA, omega=omega), step)


def euler_rates(omega0: np.ndarray, torque: np.ndarray, t_end: float) -> np.ndarray:
    inertia = np.array(INERTIA)

    def rhs(_t: float, w: np.ndarray) -> np.ndarray:
        out: np.ndarray = (torque - np.cross(w, inertia * w)) / inertia
        return out

    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_end), omega0, rtol=1e-12, atol=1e-14)
    final: np.ndarray = sol.y[:, -1]
    return final


def test_starts_at_the_initial_state() -> None:
    h = hub()
    m = h.motion()
    assert (m.t, m.sequence) == (0.0, 0)
    assert m.omega == pytest.approx((18.85, 0.0, 0.3), abs=1e-15)
    assert m.quaternion == pytest.approx((0.0, 0.0, 0.0, 1.0))
    assert m.omega_dot == (0.0, 0.0, 0.0)  # Basilisk's average over no step


def test_one_tick_per_advance_and_time_in_whole_steps() -> None:
    h = hub(step=2e-3)
    for k in range(1, 6):
        m = h.advance()
        assert m.sequence == k
        assert m.t == pytest.approx(k * 2e-3, abs=1e-15)


def test_torque_free_rates_match_euler_equations_and_conserve_momentum() -> None:
    h = hub()
    h0 = np.linalg.norm(h.motion().angular_momentum)
    for _ in range(1000):
        m = h.advance()
    expected = euler_rates(np.array([18.85, 0.0, 0.3]), np.zeros(3), 1.0)
    np.testing.assert_allclose(m.omega, expected, rtol=0, atol=1e-8)
    assert np.linalg.norm(m.angular_momentum) == pytest.approx(h0, rel=1e-12)


def test_applied_torque_about_the_body_origin_drives_euler_equations() -> None:
    torque = np.array([0.02, -0.01, 0.005])
    h = hub()
    h.set_wrench((0.0, 0.0, 0.0), torque)
    for _ in range(500):
        m = h.advance()
    expected = euler_rates(np.array([18.85, 0.0, 0.3]), torque, 0.5)
    np.testing.assert_allclose(m.omega, expected, rtol=0, atol=1e-8)


def test_force_gives_the_non_conservative_acceleration_of_the_origin() -> None:
    # Along the spin axis the body frame does not turn under the force: exactly F/M.
    h = hub(omega=(18.85, 0.0, 0.0))
    h.set_wrench((1.2, 0.0, 0.0), (0.0, 0.0, 0.0))
    m = h.advance()
    assert m.acceleration == pytest.approx((1.2 / MASS, 0.0, 0.0), abs=1e-9)
    # A force through the centre of mass exerts no torque: the rates do not change.
    assert m.omega == pytest.approx((18.85, 0.0, 0.0), abs=1e-12)


def test_angular_acceleration_is_the_step_average() -> None:
    h = hub()
    before = np.array(h.advance().omega)
    m = h.advance()
    np.testing.assert_allclose(m.omega_dot, (np.array(m.omega) - before) / h.step, atol=1e-9)
    # ... which is Euler's equation at the middle of the step, to second order in h.
    mid = 0.5 * (before + np.array(m.omega))
    inertia = np.array(INERTIA)
    euler = -np.cross(mid, inertia * mid) / inertia
    assert np.linalg.norm(euler) > 0.5  # the nutation is really there
    np.testing.assert_allclose(m.omega_dot, euler, atol=1e-5)


def test_attitude_follows_a_pure_spin() -> None:
    p = 18.85
    h = hub(omega=(p, 0.0, 0.0))
    for _ in range(100):
        m = h.advance()
    y_inertial = rotate(m.quaternion, (0.0, 1.0, 0.0))
    np.testing.assert_allclose(y_inertial, (0.0, math.cos(p * 0.1), math.sin(p * 0.1)), atol=1e-9)


def test_mrp_and_quaternion_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        sigma = quaternion_to_mrp(q)
        assert np.linalg.norm(sigma) <= 1.0 + 1e-12
        back = np.array(mrp_to_quaternion(sigma))
        assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-12


def test_impulse_changes_the_rates_by_inverse_inertia() -> None:
    h = hub()
    h.advance()
    before = np.array(h.motion().omega)
    after = np.array(h.apply_impulse((0.0, 0.0, 0.044)).omega)
    np.testing.assert_allclose(after - before, (0.0, 0.0, 0.1), atol=1e-14)
    h.advance()  # and the integration carries on from the new rates
    assert h.motion().omega[2] == pytest.approx(after[2], abs=0.05)


def test_bad_wrench_is_rejected_and_the_last_one_kept() -> None:
    h = hub()
    h.set_wrench((1.0, 0.0, 0.0), (0.0, 0.1, 0.0))
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1e9, 0.0, 0.0)):
        with pytest.raises(ParameterError, match="force"):
            h.set_wrench(bad, (0.0, 0.0, 0.0))
    with pytest.raises(ParameterError, match="torque"):
        h.set_wrench((0.0, 0.0, 0.0), (0.0, math.nan, 0.0))
    with pytest.raises(ParameterError, match="3 components"):
        h.set_wrench((0.0, 0.0), (0.0, 0.0, 0.0))
    assert h.wrench == ((1.0, 0.0, 0.0), (0.0, 0.1, 0.0))
    assert all(math.isfinite(v) for v in h.advance().omega)


@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan, 2.0, 1.0000005e-3])
def test_bad_step_is_rejected(step: float) -> None:
    with pytest.raises(ParameterError, match="step"):
        hub(step=step)


def test_spec_from_parameters_needs_a_body_mass() -> None:
    params = DamperParameters(
        inertia_spin=0.48,
        inertia_transverse=0.4,
        slider_mass=0.24,
        slider_offset=0.15,
        slider_stiffness=103.0,
        slider_damping=5.0,
        spin_rate=18.85,
    )
    with pytest.raises(ParameterError, match=r"body\.mass"):
        HubSpec.from_parameters(params)
    spec = HubSpec.from_parameters(params.replace(body_mass=12.0, mount="free"))
    assert spec.mass == 12.0
    assert spec.inertia == (0.48, 0.4, 0.4)
    assert spec.omega == (18.85, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": math.nan}, "mass"),
        ({"inertia": (0.4, 0.0, 0.4)}, "inertia"),
        ({"omega": (math.inf, 0.0, 0.0)}, "omega"),
    ],
)
def test_bad_spec_is_rejected(kwargs: dict[str, object], match: str) -> None:
    base: dict[str, object] = {"mass": MASS, "inertia": INERTIA, "omega": (1.0, 0.0, 0.0)}
    base.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        HubSpec(**base)  # type: ignore[arg-type]


def test_lockstep_motion_modes_under_a_lateral_force() -> None:
    # A constant body-axes force across the spin axis: Basilisk's step-average
    # acceleration lags by about p h / 2 of rotation; "corrected" brings it to F/M
    # to second order, "held" is F/M exactly.
    p, h_step, force = 18.85, 1e-3, (0.0, 1.2, 0.0)
    h = hub(omega=(p, 0.0, 0.1), step=h_step)
    h.set_wrench(force, (0.0, 0.0, 0.0))
    for _ in range(3):
        h.advance()
    exact = np.array(force) / MASS
    raw = np.array(h.lockstep_motion("basilisk")[1])
    corrected = np.array(h.lockstep_motion("corrected")[1])
    held = np.array(h.lockstep_motion("held")[1])
    np.testing.assert_allclose(held, exact, atol=1e-15)
    lag = np.linalg.norm(raw - exact) / np.linalg.norm(exact)
    assert lag == pytest.approx(0.5 * p * h_step, rel=0.02)
    assert np.linalg.norm(corrected - exact) / np.linalg.norm(exact) < 1e-2 * lag
    # The angular acceleration at t_k: extrapolated averages against Euler's equation.
    w = np.array(h.motion().omega)
    inertia = np.array(INERTIA)
    euler = -np.cross(w, inertia * w) / inertia
    np.testing.assert_allclose(h.lockstep_motion("corrected")[0], euler, atol=1e-5)
    np.testing.assert_allclose(h.lockstep_motion("held")[0], euler, atol=1e-12)
    with pytest.raises(ParameterError, match="acceleration"):
        h.lockstep_motion("guess")


def test_reset_starts_over() -> None:
    h = hub()
    h.set_wrench((0.0, 0.0, 0.0), (0.1, 0.0, 0.0))
    for _ in range(10):
        h.advance()
    h.reset()
    m = h.motion()
    assert (m.t, m.sequence) == (0.0, 0)
    assert m.omega == pytest.approx((18.85, 0.0, 0.3), abs=1e-15)
    assert h.wrench == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
