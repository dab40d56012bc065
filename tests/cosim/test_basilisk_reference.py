"""Basilisk alone (hub + linearTranslationOneDOFStateEffector) against the suite.

The peer's monolithic model and the suite's coupled free-floating model are the
same physics under the mapping of hosts.basilisk.reference: their fitted t_hat and
nutation frequency agree with the suite's prediction to 4e-5 and 2e-6 (small
amplitude, so the linear prediction holds), including a strongly reduced mass
(M = 5 m) and an asymmetric body (Iz = 1.2 Iy), and sample by sample with the
suite's own integration.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from basilisk_support import require_basilisk

from nutation_sim.cli import main as cli_main
from nutation_sim.config.shipped import spin_table
from nutation_sim.core import DamperParameters, InitialState, predict, simulate
from nutation_sim.errors import InputFileError, ParameterError
from nutation_sim.hosts.basilisk import BasiliskReference
from studies.basilisk_reference import compare_reference, fit_reference, transient_time

#: Lateral rate after the impulse [rad/s]: small enough for the linear prediction.
R0 = 0.03
#: The spin table (config/spin_table.yaml) floating free on a 12 kg body (50 slider masses).
TABLE_M50, _ = spin_table(body_mass=12.0)


@pytest.fixture(autouse=True)
def _basilisk() -> None:
    require_basilisk()


def reduced_mass_case() -> DamperParameters:
    """M = 5 m: the reduced mass is 5/6 of the slider's; sigma 1.5, mu 2e-2."""
    base = DamperParameters.from_groups(
        spin_rate=12.0,
        inertia_ratio=1.5,
        mass_ratio=2e-2,
        frequency_ratio=1.3,
        damping_ratio=0.3,
        inertia_transverse=0.5,
        slider_offset=0.2,
        mount="pivot",
    )
    return base.replace(mount="free", body_mass=5.0 * base.slider_mass)


def asymmetric_case() -> DamperParameters:
    """Iz = 1.2 Iy, sigma = Ix / Iy = 1.6, M = 50 m."""
    base = DamperParameters.from_groups(
        spin_rate=15.0,
        inertia_ratio=1.6,
        mass_ratio=1e-2,
        frequency_ratio=1.1,
        damping_ratio=0.5,
        inertia_transverse=0.4,
        slider_offset=0.15,
    )
    return base.replace(inertia_transverse_z=0.48, mount="free", body_mass=50.0 * base.slider_mass)


@pytest.mark.slow
@pytest.mark.parametrize(
    "params",
    [TABLE_M50, reduced_mass_case(), asymmetric_case()],
    ids=["spin_table_M50m", "reduced_M5m", "asymmetric_Iz1.2Iy"],
)
def test_basilisk_alone_agrees_with_the_coupled_free_prediction(params: DamperParameters) -> None:
    # Short runs: the transient plus 1.5 t_hat is plenty for a noise-free fit.
    pred = predict(params, "coupled")
    assert pred.t_hat is not None
    duration = transient_time(params) + 1.5 * pred.t_hat
    c = compare_reference(params, InitialState(r=R0), duration=duration)
    assert c.max_travel < c.travel  # no end stop reached: Basilisk's rail has none
    assert abs(c.t_hat_ratio - 1.0) < 4e-5
    assert abs(c.frequency_ratio - 1.0) < 2e-6
    assert c.momentum_drift < 1e-10  # Basilisk conserves |H| to round-off at 1 kHz


def test_basilisk_alone_matches_the_suites_integration_sample_by_sample() -> None:
    params = TABLE_M50
    initial = InitialState(q=0.02, r=R0, y=0.002)
    run = BasiliskReference(params, initial, step=1e-3).run(2.0, rate=50.0)
    suite = simulate(params, "coupled", initial, duration=2.0, rate=50.0)
    np.testing.assert_allclose(run.t, suite.t, atol=1e-12)
    np.testing.assert_allclose(run.omega[:, 1], suite.q, atol=1e-9)
    np.testing.assert_allclose(run.omega[:, 2], suite.r, atol=1e-9)
    np.testing.assert_allclose(run.rho, suite.y, atol=1e-10)
    # The attitude too (quaternions up to sign).
    dots = np.abs(np.sum(run.quaternion * suite.quaternion, axis=1))
    assert np.all(dots > 1.0 - 1e-12)


def test_fit_reference_reports_a_decay() -> None:
    run = BasiliskReference(TABLE_M50, InitialState(r=R0)).run(6.0)
    fit = fit_reference(run)
    assert fit.t_hat is not None and 4.0 < fit.t_hat < 5.0
    assert fit.nutation_frequency == pytest.approx(2.8637, rel=1e-3)


def test_reference_rejects_bad_runs() -> None:
    ref = BasiliskReference(TABLE_M50)
    for duration in (0.0, -1.0, math.nan):
        with pytest.raises(ParameterError, match="duration"):
            ref.run(duration)
    with pytest.raises(ParameterError, match="rate"):
        ref.run(1.0, rate=math.inf)
    pivot = TABLE_M50.replace(mount="pivot", body_mass=None)
    with pytest.raises(ParameterError, match=r"body\.mass"):
        BasiliskReference(pivot)


def test_reference_csv_is_what_nutation_sim_fit_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    params = TABLE_M50
    run = BasiliskReference(params, InitialState(r=R0)).run(8.0)
    csv = run.write_csv(tmp_path / "run.csv")
    skip = transient_time(params)
    monkeypatch.setattr(cli_main, "SUBCOMMAND_MODULES", ("fit",))
    code = cli_main.main(
        [
            "fit",
            str(csv),
            "--json",
            "--no-bias",  # truth rates: the same fit as fit_reference's (no gyro bias)
            "--skip-transient",
            str(skip),
            "--inertia",
            "0.48",
            "0.4",
            "0.4",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["t_hat"] == pytest.approx(fit_reference(run, skip).t_hat, rel=1e-9)
    with pytest.raises(InputFileError, match="cannot write"):
        run.write_csv(tmp_path / "missing" / "run.csv")
