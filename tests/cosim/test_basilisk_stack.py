"""Basilisk alone on a minor-axis hub (Ix < Iy: the stack before separation) against
the suite's coupled free-floating prediction of a growing nutation.

Basilisk's hub with the translating-mass effector (``linearTranslationOneDOFStateEffector``)
and the same parameters, from a small lateral rate so that the linear prediction holds:
the growth rate fitted to its hub rates agrees with the predicted one within 1e-3
(measured: about 1e-5) at three stack points, and the nutation turns the way Omega =
p (sigma - 1) < 0 says.
"""

from __future__ import annotations

import math

import pytest
from basilisk_support import require_basilisk

from nutation_sim.config.shipped import spin_table
from nutation_sim.core import InitialState, predict
from nutation_sim.estimation import FitStatus
from nutation_sim.hosts.basilisk import BasiliskReference
from studies.basilisk_reference import fit_reference, transient_time

#: Lateral rate at the start [rad/s]: small, so that the linear prediction holds.
R0 = 0.01
#: The spin table's slider floating free on a 12 kg hub.
TABLE_M50, _ = spin_table(body_mass=12.0)


@pytest.fixture(autouse=True)
def _basilisk() -> None:
    require_basilisk()


@pytest.mark.slow
@pytest.mark.parametrize("sigma", [0.5, 0.7, 0.9])
def test_basilisk_growth_agrees_with_the_coupled_free_prediction(sigma: float) -> None:
    params = TABLE_M50.replace(inertia_spin=sigma * TABLE_M50.inertia_transverse)
    pred = predict(params, "coupled")
    assert pred.regime == "growth" and pred.growth_rate is not None
    assert pred.nutation_root is not None
    # The transient, then a threefold growth: enough for a noise-free fit.
    duration = transient_time(params) + math.log(3.0) / pred.growth_rate
    run = BasiliskReference(params, InitialState(r=R0), 1e-3).run(duration, 100.0)
    fit = fit_reference(run)
    assert fit.status is FitStatus.GROWING and fit.t_grow is not None
    assert abs(fit.alpha / pred.growth_rate - 1.0) < 1e-3
    assert fit.nutation_frequency == pytest.approx(-pred.nutation_root.imag, rel=1e-5)
    assert run.max_travel < params.slider_travel  # Basilisk's rail has no end stops
    assert run.momentum_drift < 1e-10
