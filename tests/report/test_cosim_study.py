"""The coupling study: the measured order of the coupling error is the stated one."""

from __future__ import annotations

import pytest

from nutation_sim.config.shipped import spin_table
from nutation_sim.report.cosim_study import coupling_study, measured_order, study_markdown

TABLE, TABLE_INITIAL = spin_table()  # config/spin_table.yaml, free, M = 20 kg


def test_measured_order_of_a_power_law() -> None:
    steps = [1e-3, 2e-3, 5e-3, 1e-2]
    assert measured_order(steps, [3.0 * h**2 for h in steps]) == pytest.approx(2.0)


def test_coupling_error_orders_are_the_stated_ones() -> None:
    # core/effector.py states: predictor second order, zero-order hold first order,
    # for t_hat and the nutation frequency (the rates carry a first-order start-up
    # offset: the host's first acceleration lacks the slider's reaction).
    result = coupling_study(TABLE, TABLE_INITIAL, duration=8.0, steps=(0.002, 0.005, 0.01))
    orders = result.orders
    assert 1.7 < orders["predictor"]["t_hat"] < 2.4, orders
    assert 1.7 < orders["predictor"]["frequency"] < 2.4, orders
    assert 0.8 < orders["zoh"]["t_hat"] < 1.2, orders
    assert 0.8 < orders["zoh"]["frequency"] < 1.2, orders
    # And the size: at 2 ms the predictor is far inside the co-simulation's tolerances
    # (1 % on t_hat, 0.1 % on the nutation frequency).
    first = next(p for p in result.points if p.coupling == "predictor" and p.step == 0.002)
    assert abs(first.t_hat_error) < 1e-4 and abs(first.frequency_error) < 1e-5
    assert first.momentum_drift < 1e-8
    text = study_markdown(result, "spin table")
    assert "| predictor | 2 |" in text and "measured order" in text
