"""Basilisk against the suite (studies.basilisk_comparison) on one point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from basilisk_support import basilisk_required, require_basilisk

from nutation_sim.report.cosim_study import measured_order
from studies.basilisk_comparison import (
    CouplingPoint,
    coupling_errors,
    coupling_markdown,
    run_point,
    study_points,
    write_report,
)


def test_missing_basilisk_fails_only_where_required(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUTATION_BASILISK", "required")
    assert basilisk_required()
    monkeypatch.setenv("CI", "true")  # CI alone does not require the optional extra
    monkeypatch.delenv("NUTATION_BASILISK")
    assert not basilisk_required()
    monkeypatch.setenv("NUTATION_BASILISK", "optional")
    assert not basilisk_required()


def test_study_point_rows_agree_and_report_is_written(tmp_path: Path) -> None:
    require_basilisk()
    name, params, r0 = study_points()[0]  # the spin table, M = 50 m
    row = run_point(name, params, r0)
    assert abs(row.t_hat_ratio_basilisk - 1.0) < 4e-5
    assert abs(row.frequency_ratio_basilisk - 1.0) < 2e-6
    assert row.t_hat_basilisk == pytest.approx(row.t_hat_suite, rel=1e-8)
    assert row.momentum_drift_basilisk < 1e-10
    md, js = write_report([row], tmp_path)
    assert "spin table, M = 50 m" in md.read_text()
    payload = json.loads(js.read_text())
    assert payload["rows"][0]["t_hat_ratio_basilisk"] == pytest.approx(row.t_hat_ratio_basilisk)


def test_lockstep_cosimulation_keeps_the_agreement() -> None:
    require_basilisk()
    name, params, r0 = study_points()[0]
    row = run_point(name, params, r0, step=5e-3, cosim=True)
    assert row.t_hat_cosim is not None and row.frequency_cosim is not None
    assert abs(row.t_hat_cosim / row.t_hat_predicted - 1.0) < 1e-2
    assert abs(row.frequency_cosim / row.frequency_predicted - 1.0) < 1e-3
    assert row.momentum_drift_cosim is not None and row.momentum_drift_cosim < 1e-3


def test_coupling_error_orders() -> None:
    require_basilisk()
    _, params, r0 = study_points()[0]
    points = coupling_errors(params, r0, steps=(0.01, 0.005))
    by_mode: dict[str, list[CouplingPoint]] = {}
    for c in points:
        by_mode.setdefault(c.acceleration, []).append(c)
    orders = {
        mode: measured_order([c.step for c in pts], [c.t_hat_error for c in pts])
        for mode, pts in by_mode.items()
    }
    assert 1.6 < orders["corrected"] < 2.6  # second order: Basilisk's readings brought to t_k
    assert 0.7 < orders["basilisk"] < 1.3  # first order: the step averages as reported
    assert "measured order of the t_hat error, `corrected`" in coupling_markdown(points)
