"""``nutation-sim predict``: JSON and table output, parameter sources, clean errors."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from nutation_sim.cli.main import main
from nutation_sim.core.analytic.prediction import REGIMES

CONFIG = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim" / "config"
SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"
GROUPS = [
    "--spin-rate",
    str(6 * math.pi),
    "--inertia-ratio",
    "1.2",
    "--mass-ratio",
    "1.35e-2",
    "--frequency-ratio",
    "1.1",
    "--damping-ratio",
    "0.5",
]
KEYS = {
    "model",
    "roots",
    "nutation_root",
    "t_hat",
    "t_hat_approx",
    "y_max_approx",
    "omega_n_optimal",
    "stable",
    "parameters",
    "groups",
}


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, object]:
    assert main(["predict", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return json.loads(out)


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_json_for_both_models(model: str, capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, *GROUPS, "--initial-r", "0.3", "--model", model)
    assert set(data) >= KEYS
    assert data["model"] == model and data["stable"] is True
    assert len(data["roots"]) == 4 and all(len(r) == 2 for r in data["roots"])
    assert 2.0 < data["t_hat"] < 6.0
    assert data["y_max_approx"] > 0
    assert data["groups"]["mass_ratio"] == pytest.approx(1.35e-2)
    if model == "coupled":
        assert data["t_hat_paper"] > data["t_hat"]


def test_groups_and_si_give_the_same_answer(capsys: pytest.CaptureFixture[str]) -> None:
    by_groups = run_json(capsys, *GROUPS, "--inertia-transverse", "0.4", "--slider-offset", "0.15")
    si = by_groups["parameters"]
    by_si = run_json(
        capsys,
        "--spin-rate",
        repr(si["spin_rate"]),
        "--inertia-spin",
        repr(si["inertia_spin"]),
        "--inertia-transverse",
        "0.4",
        "--slider-mass",
        repr(si["slider_mass"]),
        "--slider-offset",
        "0.15",
        "--slider-stiffness",
        repr(si["slider_stiffness"]),
        "--slider-damping",
        repr(si["slider_damping"]),
    )
    assert by_si["t_hat"] == pytest.approx(by_groups["t_hat"], rel=1e-12)
    assert by_si["y_max_approx"] is None  # no r0 given


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ([], "t_hat (exact)"),
        (["--inertia-ratio", "0.8"], "t_grow (exact)"),
        (["--inertia-ratio", "0.8", "--model", "coupled"], "t_grow (paper model)"),
        (["--inertia-ratio", "1"], "regime                not_driven"),
    ],
)
def test_table_has_units_on_every_line(
    extra: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["predict", "--params", str(CONFIG / "spin_table.yaml"), *extra]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith(expected) for line in lines)
    # Every number is followed by its unit, exactly: "<label>  <number> <unit>", where
    # a complex root reads "<re> 1/s <im>i rad/s" and a remark may follow in brackets.
    number = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"
    unit = r"(?:rad/s|1/s|s|m|rad|\[1\])"
    quantity = rf"{number} {unit}(?: {number}i {unit})?"
    regimes = "|".join(REGIMES)
    pattern = re.compile(rf"^\S.*?\s{{2,}}(?:{quantity}|yes|no|n/a|{regimes})(?: \(.*\))?$")
    for line in lines[1:]:
        assert pattern.match(line), f"no unit after the value: {line!r}"


@pytest.mark.parametrize("name", ["spin_table.yaml", "fig3.yaml", "fig4.yaml", "fig5.yaml"])
def test_params_files(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "--params", str(CONFIG / name))
    assert data["initial_r"] > 0 and data["y_max_approx"] > 0
    ratio = data["frequency_ratio_optimal"]
    assert 1.0 < ratio < 1.1


def test_flags_override_the_file(capsys: pytest.CaptureFixture[str]) -> None:
    base = run_json(capsys, "--params", str(CONFIG / "fig3.yaml"))
    changed = run_json(
        capsys,
        "--params",
        str(CONFIG / "fig3.yaml"),
        "--frequency-ratio",
        "1.3",
        "--model",
        "coupled",
    )
    assert changed["groups"]["frequency_ratio"] == pytest.approx(1.3)
    assert changed["groups"]["mass_ratio"] == pytest.approx(base["groups"]["mass_ratio"])
    assert changed["model"] == "coupled"


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run(
        [sys.executable, "-m", "nutation_sim", "predict", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        ([*GROUPS[:-1], "nan"], "--damping-ratio must be finite"),
        (["--spin-rate", "-1", *GROUPS[2:]], "spin_rate must be positive"),
        (["--spin-rate", "10", "--inertia-ratio", "inf"], "--inertia-ratio must be finite"),
        ([*GROUPS, "--slider-mass", "3"], "contradicts --mass-ratio"),
        (["--params", "/definitely/not/here.yaml"], "not found"),
        (["--spin-rate", "10", "--mass-ratio", "0.01"], "missing"),
        ([*GROUPS, "--mount", "free"], "body_mass"),
    ],
)
def test_bad_input_one_line_exit_2(
    argv: list[str], needle: str | None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["predict", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("nutation-sim predict: error:")
    if needle:
        assert needle in err


def test_subprocess_error_has_no_traceback() -> None:
    proc = _cli(*GROUPS[:-1], "inf")
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    ok = _cli("--params", str(CONFIG / "spin_table.yaml"), "--json")
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["model"] == "paper"


def test_bad_yaml_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: {spin_rate: [1,\n", encoding="utf-8")
    assert main(["predict", "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err


GROWTH_KEYS = {
    "regime",
    "regime_note",
    "growth_rate",
    "t_grow",
    "doubling_time",
    "damping_factor_approx",
    "t_grow_approx",
}


@pytest.mark.parametrize("model", ["paper", "coupled"])
@pytest.mark.parametrize("mount", ["pivot", "free"])
def test_json_for_a_growing_nutation(
    model: str, mount: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """sigma < 1: growth rate, t_grow, doubling time and the paper's (negative) F/2."""
    args = ["--params", str(CONFIG / "spin_table.yaml"), "--inertia-ratio", "0.8"]
    args += ["--model", model, "--mount", mount, "--body-mass", "20"]
    data = run_json(capsys, *args)
    assert set(data) >= KEYS | GROWTH_KEYS
    assert data["regime"] == "growth" and data["stable"] is False and data["t_hat"] is None
    alpha = data["growth_rate"]
    assert alpha == pytest.approx(data["nutation_root"][0], rel=1e-12) and alpha > 0
    assert data["t_grow"] == pytest.approx(math.log(10) / alpha, rel=1e-12)
    assert data["doubling_time"] == pytest.approx(math.log(2) / alpha, rel=1e-12)
    assert data["damping_factor_approx"] < 0
    assert data["t_grow_approx"] == pytest.approx(
        math.log(10) / -data["damping_factor_approx"], rel=1e-12
    )
    if model == "coupled":
        assert data["t_grow_paper"] < data["t_grow"]


def test_json_at_sigma_one_says_not_driven(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "--params", str(CONFIG / "spin_table.yaml"), "--inertia-ratio", "1")
    assert data["regime"] == "not_driven" and "not driven" in data["regime_note"]
    assert data["t_hat"] is None and data["t_grow"] is None and data["nutation_root"] is None
    assert data["damping_factor_approx"] == 0.0


STACK = CONFIG / "stack_spin_table.yaml"


@pytest.mark.slow
@pytest.mark.parametrize("model", ["coupled", "paper"])
def test_stack_json(model: str, capsys: pytest.CaptureFixture[str]) -> None:
    """The shipped stack: growth, and the nutation at separation from the linear
    theory and the nonlinear run, which agree while the slider stays off its stops."""
    data = run_json(capsys, "--stack", str(STACK), "--model", model)
    assert data["model"] == model and data["regime"] == "growth"
    assert data["separation_time"] == 150.0 and data["lateral_rate"] == 0.01
    assert data["t_grow"] == pytest.approx(math.log(10) / data["growth_rate"])
    assert data["growth_factor"] == pytest.approx(math.exp(150.0 * data["growth_rate"]))
    assert data["angle_nonlinear"] == pytest.approx(data["angle_linear"], rel=1e-3)
    assert data["angle_linear"] > data["initial_angle"]
    assert data["end_stop_contacts"] == 0 and data["slider_max"] < data["slider_travel"]
    assert data["prediction"]["parameters"]["mount"] == "free"
    assert data["prediction"]["groups"]["inertia_ratio"] == pytest.approx(1.08 / 5.93)


@pytest.mark.slow
def test_stack_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["predict", "--stack", str(STACK)]) == 0
    out = capsys.readouterr().out
    for label in ("t_grow (exact)", "nutation at sep. lin.", "nutation at sep. run", "deg)"):
        assert label in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--stack", "/nonexistent/stack.yaml"], "stack file not found"),
        (["--stack", str(STACK), "--inertia-ratio", "0.5"], "drop --inertia-ratio"),
        (["--stack", str(STACK), "--params", str(CONFIG / "spin_table.yaml")], "drop --params"),
    ],
)
def test_stack_errors_are_one_line(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["predict", *argv]) != 0
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert err.strip().count("\n") == 0
