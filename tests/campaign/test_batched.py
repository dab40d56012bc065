"""The batch engine against the scalar reference: the same rows (statuses, flags,
floats within 1e-6 relative) on each model and mount, whatever the batch size; the
engine option of run_campaign and the CLI."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from campaign_helpers import SPIN_TABLE, cli, small_campaign, write_campaign

from nutation_sim.campaign import batched, parse_campaign
from nutation_sim.campaign.engine import run_campaign
from nutation_sim.campaign.equality import compare_rows
from nutation_sim.campaign.runner import run_batch
from nutation_sim.campaign.spec import CampaignSpec
from nutation_sim.campaign.store import read_results

RUNS = 24


def spec_for(model: str, mount: str, **changes: Any) -> CampaignSpec:
    """A short campaign with end-stop hits, pinning (some springs soft enough that
    omega_n < p), an impulse and a rejected draw or two."""
    doc = small_campaign(
        model=model,
        mount=mount,
        runs=RUNS,
        duration=6.0,
        impulse={"time": 0.5, "x": 0.0, "y": 0.0, "z": 0.02},
        parameters={"body.mass": 20.0},
        dispersions={
            "inertia.spin": {"dist": "normal", "rel_std": 0.02},
            "slider.damping": {"dist": "uniform", "low": 0.5, "high": 6.5},
            "slider.stiffness": {"dist": "uniform", "low": 40.0, "high": 113.0},
            "slider.travel": {"dist": "choice", "values": [0.004, 0.025]},
            "initial.r": {"dist": "uniform", "low": 0.05, "high": 0.6},
            "impulse.z": {"dist": "normal", "std": 0.01},
        },
        requirements={"t_hat_max": 5.0, "travel_margin": 0.002, "no_pinning": True},
    )
    doc.update(changes)
    return parse_campaign(doc, SPIN_TABLE.parent)


@pytest.mark.parametrize(
    ("model", "mount"), [("paper", "pivot"), ("coupled", "pivot"), ("coupled", "free")]
)
def test_batch_rows_equal_scalar_rows(model: str, mount: str) -> None:
    spec = spec_for(model, mount)
    reference = run_batch(spec, range(RUNS))
    rows = batched.run_batch_array(spec, range(RUNS))
    table = compare_rows(reference, rows, spec)
    assert table.runs == RUNS
    assert table.ok(), table
    # The campaign exercises what it should: contacts, pinning, fits.
    ok = [r for r in reference if r["status"] == "ok"]
    assert len(ok) >= RUNS // 2
    assert any(r["contacts"] for r in ok) and any(r["pinned_time"] for r in ok)
    assert any(r["fit_status"] == "CONVERGED" for r in ok)


def test_rows_do_not_depend_on_the_batch_size() -> None:
    spec = spec_for("coupled", "free")
    whole = batched.run_batch_array(spec, range(RUNS), chunk=256)
    ones = [row for i in range(RUNS) for row in batched.run_batch_array(spec, [i], chunk=1)]
    sevens = [
        row
        for start in range(0, RUNS, 7)
        for row in batched.run_batch_array(spec, range(start, min(start + 7, RUNS)), chunk=7)
    ]
    assert ones == whole
    assert sevens == whole
    backwards = batched.run_batch_array(spec, range(RUNS - 1, -1, -1))
    assert backwards[::-1] == whole


@pytest.mark.slow
def test_run_campaign_engines_agree(tmp_path: Path) -> None:
    spec = spec_for("paper", "pivot", runs=8, batch_size=4)
    a = run_campaign(spec, tmp_path / "batch", workers=1, engine="batch")
    b = run_campaign(spec, tmp_path / "scalar", workers=1, engine="scalar")
    assert a.summary["command"]["engine"] == "batch"
    assert b.summary["command"]["engine"] == "scalar"
    rows_a = read_results(tmp_path / "batch" / "results.parquet").to_pylist()
    rows_b = read_results(tmp_path / "scalar" / "results.parquet").to_pylist()
    assert compare_rows(rows_b, rows_a, spec).ok()
    assert a.summary["failures"] == b.summary["failures"]


@pytest.mark.slow
def test_cli_engine_option(tmp_path: Path) -> None:
    path = write_campaign(tmp_path / "c.yaml", small_campaign(runs=4, duration=3.0))
    bad = cli("montecarlo", str(path), "--out", str(tmp_path / "o"), "--engine", "gpu")
    assert bad.returncode == 2 and "--engine" in bad.stderr
    good = cli(
        "montecarlo",
        str(path),
        "--out",
        str(tmp_path / "o"),
        "--engine",
        "scalar",
        "--workers",
        "1",
    )
    assert good.returncode == 0, good.stderr
    assert (tmp_path / "o" / "summary.json").is_file()
