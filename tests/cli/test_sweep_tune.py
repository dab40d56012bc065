"""``nutation-sim sweep`` and ``tune`` through the CLI."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.cli import main as cli_main
from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import DamperParameters, InitialState, predict, simulate

SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"
SPIN_TABLE = SRC / "config" / "spin_table.yaml"
PNG = b"\x89PNG\r\n\x1a\n"
GROUPS = ["--spin-rate", "11.3", "--inertia-ratio", "1.2", "--mass-ratio", "6.46e-4"]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_main, "SUBCOMMAND_MODULES", ("predict", "sweep", "tune", "simulate"))
        code = cli_main.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_sweep_equals_predict(model: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "sweep",
        *GROUPS,
        "--frequency-ratio",
        "0.95:1.4:10",
        "--damping-ratio",
        "0.2,0.5,0.9",
        "--model",
        model,
        "--json",
        "-",
    ]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["points"] == 30 and d["order"][3:] == ["frequency_ratio", "damping_ratio"]
    table = np.array(d["t_hat"], dtype=object).reshape(10, 3)
    checked = 0
    for i, f in enumerate(d["axes"]["frequency_ratio"]):
        for j, lam in enumerate(d["axes"]["damping_ratio"]):
            params = DamperParameters.from_groups(
                spin_rate=11.3,
                inertia_ratio=1.2,
                mass_ratio=6.46e-4,
                frequency_ratio=f,
                damping_ratio=lam,
            )
            pred = predict(params, model)
            if table[i, j] is None:
                # Unstable (or undamped) point: predict says so too.
                assert pred.t_hat is None or not pred.stable
            else:
                assert table[i, j] == pytest.approx(pred.t_hat, rel=1e-12)
                checked += 1
    assert checked >= 20
    assert len(d["optima"]) == 3


def test_sweep_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        [
            "sweep",
            "--params",
            str(SPIN_TABLE),
            "--frequency-ratio",
            "0.9:1.5:61",
            "--out",
            str(tmp_path / "s"),
            "--approx",
        ],
        capsys,
    )
    assert code == 0, err
    assert err == ""  # no progress bar when stderr is not a terminal
    assert "least t_hat" in out
    rows = list(csv.DictReader((tmp_path / "s" / "sweep.csv").open()))
    assert len(rows) == 61
    assert rows[0]["t_hat"] == "inf"  # omega_n < p: unstable
    best = min(rows, key=lambda r: float(r["t_hat"]))
    params, model, _ = load_parameters(SPIN_TABLE)
    assert 1.0 < float(best["frequency_ratio"]) < 1.1
    assert (tmp_path / "s" / "sweep.png").read_bytes().startswith(PNG)
    d = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert d["optima"][0]["t_hat"] == pytest.approx(float(best["t_hat"]))
    at_11 = next(r for r in rows if math.isclose(float(r["frequency_ratio"]), 1.1))
    assert float(at_11["t_hat"]) == pytest.approx(predict(params, model).t_hat, rel=1e-9)


def test_sweep_chunks_agree(capsys: pytest.CaptureFixture[str]) -> None:
    base = ["sweep", *GROUPS, "--frequency-ratio", "1.0:1.5:50", "--damping-ratio", "0.1:1:7"]
    code, one, _ = run([*base, "--json", "-"], capsys)
    code2, many, _ = run([*base, "--json", "-", "--chunk-size", "13"], capsys)
    assert code == code2 == 0
    assert json.loads(one)["t_hat"] == json.loads(many)["t_hat"]


@pytest.mark.parametrize(
    "bad",
    [
        ["--frequency-ratio", "1:2"],
        ["--frequency-ratio", "1:1:5"],
        ["--frequency-ratio", "a:b:3"],
        ["--frequency-ratio", "1:2:0"],
        ["--frequency-ratio", "nan"],
        ["--frequency-ratio", "1:inf:4"],
        ["--frequency-ratio", "1.1"],
        ["--frequency-ratio", "1:2:5", "--inertia-ratio", "1.1:2.5:5"],
        ["--frequency-ratio", "1:2:5", "--x", "damping_ratio"],
        ["--frequency-ratio", "1:2:5", "--chunk-size", "0"],
    ],
)
def test_sweep_bad_arguments(bad: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sweep", "--params", str(SPIN_TABLE), *bad]
    code, _, err = run(argv, capsys)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_tune_respects_travel(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params_file = tmp_path / "tuned.yaml"
    argv = [
        "tune",
        "--spin-rate",
        "18.85",
        "--inertia-spin",
        "0.48",
        "--inertia-transverse",
        "0.4",
        "--slider-mass",
        "0.24",
        "--slider-offset",
        "0.15",
        "--slider-travel",
        "0.008",
        "--initial-r",
        "0.3",
        "--margin",
        "0.02",
        "--json",
        "--write-params",
        str(params_file),
    ]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["amplitude"] == "linear" and d["constraint_active"] is True
    assert d["optimum"]["y_max"] <= 0.008 * 0.98 * (1 + 1e-9)
    assert d["unconstrained"]["y_max"] > 0.008
    assert d["optimum"]["objective"] >= d["unconstrained"]["objective"]
    # The tuned slider, simulated with its end stops, stays off them.
    tuned, model, initial = load_parameters(params_file)
    assert initial.r == pytest.approx(0.3)
    assert tuned.slider_travel == pytest.approx(0.008)
    assert tuned.frequency_ratio == pytest.approx(d["optimum"]["frequency_ratio"])
    traj = simulate(tuned, model, InitialState(r=0.3), duration=12.0, rate=200.0)
    assert int(traj.contact_count[-1]) == 0
    assert float(np.max(np.abs(traj.y))) <= 0.008
    assert float(np.max(np.abs(traj.y))) == pytest.approx(d["optimum"]["y_max"], rel=0.03)
    assert predict(tuned, model).t_hat == pytest.approx(d["optimum"]["t_hat"], rel=1e-9)


def test_tune_inactive_constraint_and_text(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["tune", "--params", str(SPIN_TABLE), "--slider-travel", "0.1", "--amplitude", "approx"]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert "inactive" in out and "paper's approximate formula" in out
    code, out, _ = run([*argv, "--json"], capsys)
    d = json.loads(out)
    assert d["constraint_active"] is False
    assert d["optimum"]["frequency_ratio"] == pytest.approx(
        d["unconstrained"]["frequency_ratio"], rel=1e-6
    )


@pytest.mark.parametrize(
    "bad",
    [
        ["--initial-r", "0"],
        ["--initial-r", "nan"],
        ["--frequency-bounds", "2:1"],
        ["--damping-bounds", "x"],
        ["--margin", "1.5"],
        ["--slider-travel", "1e-6"],
    ],
)
def test_tune_bad_arguments(bad: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["tune", "--params", str(SPIN_TABLE), *bad], capsys)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


ASYMMETRIC = ["--params", str(SPIN_TABLE), "--model", "coupled", "--inertia-transverse-z", "0.45"]


def test_tune_approx_amplitude_on_an_asymmetric_body_is_not_applicable(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The paper's y_max does not describe Iz != Iy; tune says so, uses the exact
    linear response and goes on."""
    base = ["tune", *ASYMMETRIC, "--initial-r", "0.3", "--grid", "21", "--json"]
    code, out, err = run([*base, "--amplitude", "approx"], capsys)
    assert code == 0, err
    approx = json.loads(out)
    assert approx["amplitude"] == "linear"
    assert "Iz = Iy" in approx["not_applicable"]["amplitude_approx"]
    code, out, err = run([*base, "--amplitude", "linear"], capsys)
    assert code == 0, err
    linear = json.loads(out)
    assert linear["not_applicable"] == {}
    assert approx["optimum"] == linear["optimum"]
    code, out, err = run([*base[:-1], "--amplitude", "approx"], capsys)
    assert code == 0, err
    assert "not applicable" in out and "exact linear response" in out
    # A symmetric body keeps the paper's formula.
    sym = ["tune", "--params", str(SPIN_TABLE), "--initial-r", "0.3", "--grid", "21", "--json"]
    code, out, err = run([*sym, "--amplitude", "approx"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["amplitude"] == "approx" and d["not_applicable"] == {}


def test_sweep_of_an_asymmetric_body_marks_f_half_not_applicable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", *ASYMMETRIC, "--frequency-ratio", "1.0:1.5:11", "--approx"]
    code, out, err = run([*argv, "--out", str(tmp_path)], capsys)
    assert code == 0, err
    assert "t_hat_approx: not applicable everywhere" in out
    d = json.loads((tmp_path / "sweep.json").read_text())
    assert "Iz = Iy" in d["not_applicable"]["t_hat_approx"]
    assert all(v is None for v in np.ravel(np.array(d["t_hat_approx"], dtype=object)))
    assert sum(v is not None for v in np.ravel(np.array(d["t_hat"], dtype=object))) > 5
    with (tmp_path / "sweep.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 11 and {r["t_hat_approx"] for r in rows} == {"n/a"}
    assert (tmp_path / "sweep.png").read_bytes().startswith(PNG)


def test_sweep_across_sigma_one_marks_the_minor_axis_points(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = [
        "sweep",
        "--spin-rate",
        "18.85",
        "--inertia-ratio",
        "0.8:1.5:8",
        "--mass-ratio",
        "1.35e-2",
        "--damping-ratio",
        "0.5",
        "--frequency-ratio",
        "1.1",
        "--model",
        "coupled",
        "--json",
        "-",
    ]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    d = json.loads(out)
    assert "sigma = Ix/Iy <= 1" in d["not_applicable"]["t_hat_approx"]
    sigmas = d["axes"]["inertia_ratio"]
    approx = np.ravel(np.array(d["t_hat_approx"], dtype=object))
    assert [v is None for v in approx] == [s <= 1.0 for s in sigmas]
