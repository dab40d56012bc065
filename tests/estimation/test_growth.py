"""The estimators on a growing nutation (alpha > 0: a minor-axis spinner, e.g. the
stack before separation): t_grow and its interval, the bound, a simulate + fit of a
growing run against the prediction."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from estimation_signals import make_signal

from nutation_sim.cli.main import main
from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.errors import ParameterError
from nutation_sim.estimation import (
    FitStatus,
    OnlineDecayEstimator,
    crb_alpha,
    crb_t_grow,
    fit_decay,
    growth_time,
    growth_time_interval,
)
from nutation_sim.estimation.result import Z95, build_fit

LN10 = math.log(10.0)
GROW_ALPHA, GROW_OMEGA = 0.25, 4.07  # [1/s, rad/s]


def test_growth_time() -> None:
    assert growth_time(0.25) == pytest.approx(LN10 / 0.25)
    assert growth_time(0.0) is None
    assert growth_time(-0.1) is None
    assert growth_time(math.nan) is None


def test_growth_time_interval_delta_method() -> None:
    alpha, std = 0.25, 0.01
    lo, hi = growth_time_interval(alpha, std)  # type: ignore[misc]
    half = Z95 * LN10 * std / alpha**2
    assert (lo, hi) == pytest.approx((LN10 / alpha - half, LN10 / alpha + half))


def test_growth_time_interval_mapped_when_skewed() -> None:
    alpha, std = 0.25, 0.1  # relative std 0.4: the ends of the alpha interval are mapped
    interval = growth_time_interval(alpha, std)
    assert interval is not None
    lo, hi = interval
    assert lo == pytest.approx(LN10 / (alpha + Z95 * std))
    assert hi == pytest.approx(LN10 / (alpha - Z95 * std))
    # The alpha interval reaching 0: no upper bound; wholly <= 0: no interval.
    assert growth_time_interval(0.05, 0.1) == (pytest.approx(LN10 / (0.05 + Z95 * 0.1)), None)
    assert growth_time_interval(-0.5, 0.1) is None
    assert growth_time_interval(0.2, math.inf) is None


def test_build_fit_growing_has_t_grow_not_t_hat() -> None:
    fit = build_fit(
        method="x",
        alpha=0.25,
        alpha_std=0.005,
        nutation_frequency=4.0,
        nutation_frequency_std=0.01,
        amplitude=0.1,
        samples=500,
        time=5.0,
        noise_std=1e-3,
        detection_statistic=1e4,
        detection_threshold=30.0,
        converge_rel_std=0.1,
    )
    assert fit.status is FitStatus.GROWING and fit.converged
    assert fit.t_hat is None and fit.t_hat_interval is None
    assert fit.t_grow == pytest.approx(LN10 / 0.25)
    assert fit.t_grow_interval == growth_time_interval(0.25, 0.005)
    data = fit.to_dict()
    assert data["status"] == "GROWING" and data["t_grow"] == fit.t_grow
    fields = fit.message_fields()
    assert fields["has_t_hat"] is False and fields["alpha"] == 0.25
    assert all(not isinstance(v, float) or math.isfinite(v) for v in fields.values())


def test_crb_t_grow() -> None:
    c = 1e-6
    assert crb_t_grow(alpha=0.25, crb_alpha_value=c) == pytest.approx((LN10 / 0.0625) ** 2 * c)
    with pytest.raises(ParameterError, match="alpha > 0"):
        crb_t_grow(alpha=-0.25, crb_alpha_value=c)


def test_information_keeps_growing_with_the_record() -> None:
    """Unlike a decay, whose information saturates after a few time constants, a
    growing signal's bound keeps falling as the record lengthens."""
    kw = {"amplitude": 0.05, "noise_var": 1e-5, "dt": 0.01, "alpha": GROW_ALPHA}
    b4 = crb_alpha(samples=400, **kw)
    b8 = crb_alpha(samples=800, **kw)
    assert b8 < 0.2 * b4


def test_monte_carlo_on_growth_lands_on_the_bound() -> None:
    """Least squares on a growing circular signal at 20 dB (at the start): the spread
    of alpha is the bound's, and the t_grow intervals cover."""
    rng = np.random.default_rng(5)
    runs, duration, snr_db, amplitude = 150, 3.0, 20.0, 0.05
    alphas, covered = [], 0
    for _ in range(runs):
        s = make_signal(rng, snr_db=snr_db, duration=duration, alpha=GROW_ALPHA, omega=GROW_OMEGA)
        fit = fit_decay(s.t, s.q, s.r, elliptic=False)
        alphas.append(fit.alpha)
        lo, hi = fit.t_grow_interval or (math.inf, None)
        covered += lo <= LN10 / GROW_ALPHA and (hi is None or hi >= LN10 / GROW_ALPHA)
    noise_var = amplitude**2 / 10 ** (snr_db / 10)
    bound = crb_alpha(
        amplitude=amplitude, alpha=GROW_ALPHA, noise_var=noise_var, dt=0.01, samples=300
    )
    # 150 runs: the sample variance's relative std is sqrt(2/150) ~ 12 %; +-35 % is 3 sigma.
    mse = float(np.mean((np.array(alphas) - GROW_ALPHA) ** 2))
    assert 0.65 < mse / bound < 1.35
    # Binomial std of the coverage over 150 runs ~ 1.8 %.
    assert covered / runs > 0.89


@pytest.fixture
def growing_stack() -> DamperParameters:
    """The spin-table slider on a minor-axis body, sigma = 0.8."""
    return DamperParameters.from_groups(
        spin_rate=6.0 * math.pi,
        inertia_ratio=0.8,
        mass_ratio=1.35e-2,
        frequency_ratio=1.1,
        damping_ratio=0.5,
        inertia_transverse=0.4,
        slider_offset=0.15,
        slider_travel=0.025,
    )


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_simulate_and_fit_recover_the_predicted_growth(
    model: str, growing_stack: DamperParameters
) -> None:
    """A nonlinear run of a growing nutation with gyro noise: both estimators report
    GROWING, and the predicted growth lies in their 95 % intervals."""
    pred = predict(growing_stack, model, 0.05)
    assert pred.regime == "growth" and pred.growth_rate is not None and pred.t_grow is not None
    run = simulate(growing_stack, model, InitialState(r=0.05), duration=6.0, rate=100.0)
    rng = np.random.default_rng(17)
    noise = 2e-3  # per axis [rad/s]
    q = run.q + noise * rng.standard_normal(run.t.size)
    r = run.r + noise * rng.standard_normal(run.t.size)
    batch = fit_decay(run.t, q, r, skip_transient=1.0)
    online = OnlineDecayEstimator(skip_transient=1.0)
    for ti, qi, ri in zip(run.t.tolist(), q.tolist(), r.tolist(), strict=True):
        online.update(ti, qi, ri)
    for fit in (batch, online.estimate()):
        assert fit.status is FitStatus.GROWING and fit.converged
        assert fit.t_hat is None and fit.t_grow is not None
        assert abs(fit.alpha - pred.growth_rate) < Z95 * fit.alpha_std
        assert fit.t_grow_interval is not None
        lo, hi = fit.t_grow_interval
        assert hi is not None and lo <= pred.t_grow <= hi
        # Omega = p (sigma - 1) < 0: the nutation turns the other way in the body.
        assert pred.nutation_root is not None
        assert fit.nutation_frequency == pytest.approx(-pred.nutation_root.imag, rel=0.01)
    assert online.first_converged is not None


def test_fit_command_reports_t_grow(
    growing_stack: DamperParameters, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``nutation-sim fit`` on a CSV of a growing run: GROWING, t_grow and its interval
    in the JSON and in the text."""
    run = simulate(growing_stack, "paper", InitialState(r=0.05), duration=5.0, rate=100.0)
    rng = np.random.default_rng(23)
    q = run.q + 2e-3 * rng.standard_normal(run.t.size)
    r = run.r + 2e-3 * rng.standard_normal(run.t.size)
    csv = tmp_path / "growing.csv"
    rows = "\n".join(f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(run.t, q, r, strict=True))
    csv.write_text("t,q,r\n" + rows + "\n", encoding="utf-8")
    args = ["fit", str(csv), "--no-bias", "--skip-transient", "1.0"]
    assert main([*args, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    pred = predict(growing_stack, "paper")
    assert data["status"] == "GROWING" and data["t_hat"] is None
    lo, hi = data["t_grow_interval"]
    assert lo <= pred.t_grow <= hi  # type: ignore[operator]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "t_grow (to 10 x)" in text and "t_grow 95 % interval" in text
