"""The elliptic nutation: synthetic ellipses and the dynamics core's own output.

In the paper's model the slider acts on r only, so the nutation mode's lateral rates
trace an ellipse: z = q + i r = b1 exp((alpha + i Omega) t) + b2 exp((alpha - i Omega) t)
with a small counter-rotating b2 sharing the pole. Both estimators fit that model; a
single circular phasor reads the decay several per cent off with an interval that
never covers the truth.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from estimation_signals import ALPHA, OMEGA

from nutation_sim import core
from nutation_sim.config import paramfile
from nutation_sim.estimation import DecayFit, FitStatus, OnlineDecayEstimator, fit_decay

LN10 = math.log(10.0)
T_TRUE = LN10 / -ALPHA
CONFIG = Path(__file__).resolve().parents[2] / "ros_ws/src/nutation_sim/config/spin_table.yaml"


def _ellipse(
    rng: np.random.Generator, ratio: float, *, snr_db: float = 20.0, duration: float = 6.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b1 e^{(alpha + i Omega) t} + b2 e^{(alpha - i Omega) t} + noise, |b2| = ratio |b1|."""
    t = np.arange(round(duration * 100)) / 100.0
    b1 = 0.05 * np.exp(1j * rng.uniform(0, 2 * math.pi))
    b2 = ratio * 0.05 * np.exp(1j * rng.uniform(0, 2 * math.pi))
    z = b1 * np.exp((ALPHA + 1j * OMEGA) * t) + b2 * np.exp((ALPHA - 1j * OMEGA) * t)
    sg = math.sqrt(0.05**2 / 10 ** (snr_db / 10) / 2)
    return t, z.real + sg * rng.standard_normal(t.size), z.imag + sg * rng.standard_normal(t.size)


def _online(t: np.ndarray, q: np.ndarray, r: np.ndarray, **kw: object) -> OnlineDecayEstimator:
    est = OnlineDecayEstimator(**kw)  # type: ignore[arg-type]
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        est.update(ti, qi, ri)
    return est


def _covers(fit: DecayFit, truth: float) -> bool:
    if fit.t_hat_interval is None:
        return False
    lo, hi = fit.t_hat_interval
    return lo <= truth and (hi is None or truth <= hi)


@pytest.mark.parametrize("ratio", [0.1, 0.3])
def test_synthetic_ellipse_known_alpha(ratio: float) -> None:
    rng = np.random.default_rng(int(100 * ratio))
    t, q, r = _ellipse(rng, ratio)
    online = _online(t, q, r).estimate()
    batch = fit_decay(t, q, r)
    for fit in (online, batch):
        assert fit.status is FitStatus.CONVERGED
        assert abs(fit.alpha - ALPHA) < 4.5 * fit.alpha_std
        assert abs(fit.nutation_frequency - OMEGA) < 4.5 * fit.nutation_frequency_std
        assert _covers(fit, T_TRUE)
        semi_major = 0.05 * (1 + ratio) * math.exp(ALPHA * fit.time)
        assert fit.amplitude == pytest.approx(semi_major, rel=0.05)
    assert online.alpha == pytest.approx(batch.alpha, abs=0.3 * batch.alpha_std)
    if ratio == 0.3:
        # The circular (one-phasor) model: biased by several of its own sigmas.
        circle = _online(t, q, r, elliptic=False, min_periods=0.0).estimate()
        assert abs(circle.alpha - ALPHA) > 3 * circle.alpha_std


def test_synthetic_ellipse_coverage_monte_carlo() -> None:
    """b2/b1 = 0.3: the 95 % intervals of both estimators cover the truth 90-99 %."""
    rng = np.random.default_rng(77)
    runs = 100
    covered = {"ekf": 0, "batch": 0}
    for _ in range(runs):
        t, q, r = _ellipse(rng, 0.3, snr_db=15.0, duration=3.0)
        covered["ekf"] += _covers(_online(t, q, r).estimate(), T_TRUE)
        covered["batch"] += _covers(fit_decay(t, q, r), T_TRUE)
    for name, n in covered.items():
        assert 0.88 <= n / runs <= 1.0, (name, n)


def test_reported_frequency_is_the_dominant_rotation() -> None:
    """A mostly counter-rotating ellipse (b2 > b1) reports Omega < 0."""
    rng = np.random.default_rng(3)
    t, q, r = _ellipse(rng, 0.3, snr_db=30.0)
    fit = fit_decay(t, q, -r)  # mirrored: the dominant phasor rotates at -Omega
    online = _online(t, q, -r, nutation_frequency=-OMEGA).estimate()
    assert fit.nutation_frequency == pytest.approx(-OMEGA, abs=4.5 * fit.nutation_frequency_std)
    assert online.nutation_frequency == pytest.approx(-OMEGA, abs=4.5 * online.alpha_std + 0.01)


# -- the dynamics core -------------------------------------------------------------


SKIP = 1.0  # the estimator node's default skip_transient [s]
GYRO_NOISE = 1e-3  # [rad/s] per axis


@pytest.fixture(scope="module")
def spin_table() -> dict[str, tuple[object, float, np.ndarray, np.ndarray, np.ndarray]]:
    params, _, initial = paramfile.load_parameters(CONFIG)
    out = {}
    for model in ("paper", "coupled"):
        pred = core.predict(params, model, initial.r)
        traj = core.simulate(params, model, initial, 3 * pred.t_hat, 100.0)
        t = np.asarray(traj.t)
        # The coupled model spins up as the nutation energy is dissipated (|H| is
        # conserved): p rises by 9e-5 and the root with it, so the decay in the data is
        # that of the spin rate it had (0.18 % shorter than at the nominal p; the paper
        # model holds p constant). predict() at the mean fitted spin rate is the truth.
        p_fit = float(np.mean(np.asarray(traj.p)[t >= SKIP]))
        truth = core.predict(dataclasses.replace(params, spin_rate=p_fit), model).t_hat
        assert truth == pytest.approx(pred.t_hat, rel=3e-3)
        out[model] = (pred, truth, t, np.asarray(traj.q), np.asarray(traj.r))
    return out


@pytest.mark.parametrize("noise", [0.0, GYRO_NOISE])
@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_spin_table_simulation(
    spin_table: dict[str, tuple[object, float, np.ndarray, np.ndarray, np.ndarray]],
    model: str,
    noise: float,
) -> None:
    pred, truth, t, q, r = spin_table[model]
    rng = np.random.default_rng(61)
    q = q + noise * rng.standard_normal(t.size)
    r = r + noise * rng.standard_normal(t.size)
    prior = float(pred.nutation_frequency)  # type: ignore[attr-defined]

    est = OnlineDecayEstimator(nutation_frequency=prior, skip_transient=SKIP)
    first: DecayFit | None = None
    for ti, qi, ri in zip(t.tolist(), q.tolist(), r.tolist(), strict=True):
        est.update(ti, qi, ri)
        if first is None and est.first_converged is not None:
            first = est.estimate()
    online = est.estimate()
    batch = fit_decay(t, q, r, skip_transient=SKIP, nutation_frequency=prior)
    for fit in (online, batch):
        assert fit.status is FitStatus.CONVERGED, fit
        assert fit.t_hat is not None
        assert _covers(fit, truth), (fit.t_hat, fit.t_hat_interval, truth)
        assert fit.t_hat == pytest.approx(truth, rel=0.01)
    # The first converged estimate is already honest (within 3 of its sigmas), and
    # comes after a nutation period of data.
    assert first is not None and first.converged and first.t_hat is not None
    sigma = LN10 * first.alpha_std / first.alpha**2
    assert abs(first.t_hat - truth) < 3 * sigma, (first.t_hat, sigma, truth)
    assert est.first_converged is not None
    assert est.first_converged[0] - SKIP >= 2 * math.pi / abs(first.nutation_frequency)


def test_spin_table_misfit_beyond_a_given_noise(
    spin_table: dict[str, tuple[object, float, np.ndarray, np.ndarray, np.ndarray]],
) -> None:
    """Noise-free data, a given noise far below the misfit: the std follows the misfit."""
    _, truth, t, q, r = spin_table["paper"]
    for fit in (
        _online(t, q, r, skip_transient=SKIP, noise_std=1e-7).estimate(),
        fit_decay(t, q, r, skip_transient=SKIP, noise_std=1e-7),
    ):
        assert _covers(fit, truth), (fit.method, fit.t_hat, fit.t_hat_interval, truth)
        assert fit.noise_std > 1e-6


def test_spin_table_circular_model_is_biased(
    spin_table: dict[str, tuple[object, float, np.ndarray, np.ndarray, np.ndarray]],
) -> None:
    """The one-phasor filter (circular model) reads the paper model's decay > 2 % long."""
    _, truth, t, q, r = spin_table["paper"]
    circle = _online(t, q, r, skip_transient=SKIP, elliptic=False, min_periods=0.0).estimate()
    assert circle.t_hat is not None and circle.t_hat > 1.02 * truth
