"""The flight-like gyro (core/gyro.py): Allan deviation, each error term, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import allantools
import numpy as np
import pytest

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core.attitude import rotate
from nutation_sim.core.gyro import (
    Gyro,
    GyroSpec,
    allan_deviation,
    gauss_markov_allan_variance,
    measure_series,
    specific_force,
)
from nutation_sim.core.integrator import InitialState, Simulator
from nutation_sim.errors import ParameterError

SPIN_TABLE = Path(__file__).resolve().parents[2] / "ros_ws/src/nutation_sim/config/spin_table.yaml"


def _static(spec: GyroSpec, rate: float, n: int) -> np.ndarray:
    gyro = Gyro(spec, rate)
    times = gyro.schedule((n - 1) / rate)
    return gyro.measure(times, np.zeros((times.size, 3))).rates


def test_allan_deviation_matches_allantools() -> None:
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.standard_normal(20000)) * 1e-4 + rng.standard_normal(20000) * 1e-3
    taus = np.array([0.1, 1.0, 10.0, 100.0])
    t_ref, ref, _, _ = allantools.oadev(y, rate=10.0, data_type="freq", taus=taus)
    assert t_ref == pytest.approx(taus)
    assert allan_deviation(y, 10.0, taus) == pytest.approx(ref, rel=1e-9)


def test_allan_deviation_of_a_long_static_gyro_recovers_the_datasheet_terms() -> None:
    """2.2 days at 5 Hz, three axes: ARW read at tau = 1 s, the Gauss-Markov floor (the
    minimum of the curve) and the ARW, bias-instability and RRW coefficients from a
    weighted least-squares fit of the three Allan-variance terms, each within 10 %."""
    arw, sigma, corr, rrw, rate, n = 1e-3, 3e-4, 10.0, 2e-5, 5.0, 4_000_000
    spec = GyroSpec(
        angle_random_walk=arw,
        bias_instability=sigma,
        bias_correlation_time=corr,
        rate_random_walk=rrw,
        seed=11,
    )
    rates = _static(spec, rate, n)
    taus = np.unique(np.round(np.logspace(0.0, 4.9, 30) * rate) / rate)
    avar = np.mean([allan_deviation(rates[:, j], rate, taus) ** 2 for j in range(3)], axis=0)
    assert math.sqrt(avar[0]) == pytest.approx(arw, rel=0.10)  # ARW at tau = 1 s
    fine = np.logspace(0.0, 4.9, 2000)
    floor_model = float(np.sqrt(spec.allan_variance(fine)).min())
    assert float(np.sqrt(avar).min()) == pytest.approx(floor_model, rel=0.10)
    # AVAR is linear in N^2, sigma^2 and K^2; weights: relative error ~ sqrt(tau / T).
    basis = np.stack([1.0 / taus, gauss_markov_allan_variance(taus, 1.0, corr), taus / 3.0], 1)
    w = np.sqrt(n / rate / taus) / spec.allan_variance(taus)
    coef, *_ = np.linalg.lstsq(basis * w[:, None], avar * w, rcond=None)
    assert np.sqrt(coef) == pytest.approx([arw, sigma, rrw], rel=0.10)


def test_gauss_markov_allan_variance_limits() -> None:
    sigma, corr = 2e-4, 50.0
    short = gauss_markov_allan_variance(np.array([1e-3, 0.5]), sigma, corr)
    # tau << T: a random walk of increments 2 sigma^2 / T: AVAR ~ (2 sigma^2 / T) tau / 3.
    assert short == pytest.approx(2 * sigma**2 / corr * np.array([1e-3, 0.5]) / 3, rel=0.02)
    long = gauss_markov_allan_variance(np.array([1e5]), sigma, corr)
    assert long[0] == pytest.approx(2 * sigma**2 * corr / 1e5, rel=0.01)  # white at tau >> T
    assert np.all(np.diff(gauss_markov_allan_variance(np.array([1e-6, 9e-4, 1.1e-3]), 1, 1)) > 0)


def test_defaults_are_an_ideal_gyro() -> None:
    spec = GyroSpec()
    t = np.arange(100) / 50.0
    omega = np.stack([np.full(100, 3.0), np.sin(t), np.cos(t)], axis=1)
    out = measure_series(spec, t, omega)
    assert out.t == pytest.approx(t)
    assert out.rates == pytest.approx(omega, abs=1e-12)
    assert not out.saturated.any()
    assert spec.rate_variance(50.0) == 0.0


def test_scale_factor_misalignment_and_turn_on_bias_are_exact() -> None:
    mis = (0.0, 1e-3, -2e-3, 5e-4, 0.0, 0.0, 0.0, 3e-3, 0.0)
    spec = GyroSpec(scale_factor=(100.0, -200.0, 0.0), misalignment=mis, turn_on_bias=(1, 2, 3))
    w = np.array([[2.0, -1.0, 0.5]])
    out = Gyro(spec, 10.0).measure([0.0], w)
    m = np.eye(3) + np.diag([1e-4, -2e-4, 0.0]) + np.reshape(mis, (3, 3))
    assert out.rates[0] == pytest.approx(m @ w[0] + np.array([1.0, 2.0, 3.0]), rel=1e-14)


def test_white_noise_level_quantization_and_saturation() -> None:
    spec = GyroSpec(angle_random_walk=2e-4, quantization=1e-3, saturation=0.05, seed=4)
    gyro = Gyro(spec, 100.0)
    n = 20000
    times = gyro.schedule((n - 1) / 100.0)
    omega = np.zeros((n, 3))
    omega[:100, 1] = 0.5  # beyond the range
    out = gyro.measure(times, omega)
    assert out.saturated[:100].all() and not out.saturated[100:].any()
    assert gyro.saturated_count == 100
    assert np.abs(out.rates).max() == pytest.approx(0.05)
    lsb = out.rates / 1e-3
    assert lsb == pytest.approx(np.round(lsb), abs=1e-9)  # whole LSBs
    sd = float(np.std(out.rates[100:]))
    assert sd == pytest.approx(math.sqrt(spec.white_variance(100.0)), rel=0.03)
    assert spec.white_variance(100.0) == pytest.approx((2e-4) ** 2 * 100 + 1e-6 / 12)


def test_jitter_and_drops() -> None:
    spec = GyroSpec(timestamp_jitter=2e-3, drop_probability=0.1, seed=8)
    gyro = Gyro(spec, 50.0)
    t = gyro.schedule(200.0)
    assert np.all(np.diff(t) > 0.0)
    assert gyro.dropped_count == pytest.approx(0.1 * 10001, rel=0.1)
    assert t.size + gyro.dropped_count == 10001
    kept = np.round(t * 50.0)
    offsets = t - kept / 50.0
    assert float(np.std(offsets)) == pytest.approx(2e-3, rel=0.05)
    assert np.abs(offsets).max() <= 0.4 / 50.0 + 1e-12


def test_same_seed_same_samples_streamed_or_in_one_series() -> None:
    spec = GyroSpec(
        angle_random_walk=1e-3,
        bias_instability=1e-4,
        bias_correlation_time=5.0,
        rate_random_walk=1e-5,
        timestamp_jitter=1e-3,
        drop_probability=0.05,
        seed=21,
    )
    whole = Gyro(spec, 20.0)
    t_all = whole.schedule(10.0)
    a = whole.measure(t_all, np.zeros((t_all.size, 3))).rates
    stream = Gyro(spec, 20.0)
    rows, stamps = [], []
    for k in range(201):
        for ti in stream.schedule(k / 20.0):
            rows.append(stream.measure([ti], np.zeros((1, 3))).rates[0])
            stamps.append(ti)
    assert np.asarray(stamps) == pytest.approx(t_all, abs=0.0)
    assert np.asarray(rows) == pytest.approx(a, rel=1e-12, abs=1e-18)
    other = Gyro(GyroSpec(angle_random_walk=1e-3, seed=22), 20.0)
    t2 = other.schedule(10.0)
    assert not np.allclose(other.measure(t2, np.zeros((t2.size, 3))).rates[:10], a[:10])


def test_switching_one_term_on_keeps_the_others_draws() -> None:
    base = GyroSpec(angle_random_walk=1e-3, seed=5)
    plus = GyroSpec(angle_random_walk=1e-3, drop_probability=0.0, timestamp_jitter=0.0, seed=5)
    t = np.arange(50) / 10.0
    w = np.zeros((50, 3))
    assert measure_series(base, t, w).rates == pytest.approx(measure_series(plus, t, w).rates)
    biased = GyroSpec(angle_random_walk=1e-3, rate_random_walk=1e-4, seed=5)
    diff = measure_series(biased, t, w).rates - measure_series(base, t, w).rates
    assert np.all(np.abs(np.diff(diff, axis=0)) < 1e-4 * 5)  # only the slow walk differs


def test_rep145_variance_includes_the_bias_instability() -> None:
    spec = GyroSpec(angle_random_walk=1e-3, bias_instability=2e-4, quantization=1e-4)
    assert spec.rate_variance(80.0) == pytest.approx(1e-6 * 80 + 1e-8 / 12 + 4e-8)


def test_specific_force_centripetal_and_euler_terms() -> None:
    w = np.array([10.0, 0.0, 0.0])
    r = np.array([0.0, 0.2, 0.0])
    assert specific_force(w, np.zeros(3), r) == pytest.approx([0.0, -20.0, 0.0])
    wd = np.array([0.0, 0.0, 3.0])
    assert specific_force(np.zeros(3), wd, r) == pytest.approx([-0.6, 0.0, 0.0])
    a0 = np.array([0.1, 0.2, 0.3])
    assert specific_force(np.zeros(3), np.zeros(3), r, a0) == pytest.approx(a0)
    # Nutating spin: w = (p, q, r) gives w x (w x r) = w (w.r) - r |w|^2.
    w = np.array([10.0, 0.3, -0.2])
    assert specific_force(w, np.zeros(3), r) == pytest.approx(w * (w @ r) - r * (w @ w))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("angle_random_walk", -1.0),
        ("angle_random_walk", math.nan),
        ("bias_instability", math.inf),
        ("bias_correlation_time", 0.0),
        ("rate_random_walk", 2.0),
        ("quantization", -1e-3),
        ("saturation", -1.0),
        ("rate", -5.0),
        ("timestamp_jitter", math.nan),
        ("drop_probability", 1.0),
        ("scale_factor", (1.0, 2.0)),
        ("misalignment", (0.5,) * 9),
        ("turn_on_bias", (0.0, math.nan, 0.0)),
        ("seed", -1),
    ],
)
def test_bad_parameters_are_rejected(field: str, value: object) -> None:
    with pytest.raises(ParameterError, match=field):
        GyroSpec(**{field: value})  # type: ignore[arg-type]


def test_output_rate_needs_a_rate() -> None:
    with pytest.raises(ParameterError, match="output rate"):
        Gyro(GyroSpec(), 0.0)
    assert Gyro(GyroSpec(rate=200.0), 50.0).rate == 200.0


@pytest.mark.parametrize("mount", ["pivot", "free"])
def test_accelerometer_matches_the_second_difference_of_the_imu_point(mount: str) -> None:
    """The specific force at imu.position equals the inertial acceleration of that point,
    from a central second difference of its inertial position: R(q) r on a pivot, and
    free-floating R(q) r - (m / (m + M)) R(q) rho, the system's centre of mass held at
    the origin (nothing pushes on it). The slider is excited so that it moves."""
    params = load_parameters(SPIN_TABLE)[0].replace(mount=mount, body_mass=20.0)
    sim = Simulator(
        params, "coupled", InitialState(r=0.3, y=0.01, y_dot=-0.2), rtol=1e-12, atol=1e-15
    )
    position = np.array([0.1, -0.2, 0.3])
    share = params.slider_mass / (params.slider_mass + params.body_mass)
    h, steps = 1e-4, 40
    sim.advance(0.37)  # a while into the nutation
    points, forces, origins, attitudes = [], [], [], []
    for _ in range(steps):
        state = sim.state
        rho = np.array([params.slider_offset, state.y, 0.0])
        origin = -share * rotate(state.quaternion, rho) if mount == "free" else np.zeros(3)
        points.append(origin + rotate(state.quaternion, position))
        origins.append(np.array(sim.origin_acceleration()))
        forces.append(specific_force(state.rates, sim.rate_derivative(), position, origins[-1]))
        attitudes.append(np.array(state.quaternion) * np.array([-1.0, -1.0, -1.0, 1.0]))
        sim.advance(sim.t + h)
    errors = [
        float(
            np.linalg.norm(
                rotate(attitudes[k], (points[k + 1] - 2.0 * points[k] + points[k - 1]) / h**2)
                - forces[k]
            )
        )
        for k in range(1, steps - 1)
    ]
    # [m/s^2]; |f| ~ 40 m/s^2 (centripetal at 18.8 rad/s); the difference's truncation
    # error is p^4 |r| h^2 / 12 ~ 4e-5 m/s^2
    assert max(errors) < 1e-4
    worst_origin = max(float(np.linalg.norm(a)) for a in origins)
    if mount == "free":
        # The origin's acceleration matters here: leaving it out would miss by far more.
        assert worst_origin > 50.0 * max(errors)
    else:
        assert worst_origin == 0.0
