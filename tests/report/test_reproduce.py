"""The reproduction's parts: the spin-table case from config, pure numbers, the claims'
thresholds and the Markdown report (the whole run is tests/cli/test_reproduce.py)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.shipped import shipped_config
from nutation_sim.report import reproduce as reproduce_pkg
from nutation_sim.report.reproduce import Claim, Reproduction, spin_table_case, write_report
from nutation_sim.report.reproduce.cases import sci
from nutation_sim.report.reproduce.claims import quartic_claim
from nutation_sim.report.reproduce.markdown import render_report
from nutation_sim.report.reproduce.numbers import InverseTransforms, QuarticErrors, quartic_errors

PACKAGE = Path(reproduce_pkg.__file__).resolve().parent


def test_spin_table_case_is_the_shipped_file() -> None:
    params, _, initial = load_parameters(shipped_config())
    case = spin_table_case()
    assert case.params == params
    assert case.r0 == initial.r
    assert case.impulse == (0.0, 0.0, params.inertia_transverse * initial.r)


def test_spin_table_with_groups_changes_only_the_named_group() -> None:
    case = spin_table_case()
    changed = case.with_groups(frequency_ratio=0.9)
    before, after = case.groups, changed.to_groups()
    assert after["frequency_ratio"] == pytest.approx(0.9, rel=1e-12)
    for name in ("spin_rate", "inertia_ratio", "mass_ratio", "damping_ratio"):
        assert after[name] == pytest.approx(before[name], rel=1e-12)
    P = case.params
    assert (changed.inertia_transverse, changed.slider_offset, changed.slider_travel) == (
        P.inertia_transverse,
        P.slider_offset,
        P.slider_travel,
    )


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("module", ["cases", "numbers", "claims", "markdown"])
def test_only_the_figures_use_matplotlib(module: str) -> None:
    assert "matplotlib" not in _imports(PACKAGE / f"{module}.py")
    assert "matplotlib" in _imports(PACKAGE / "figures.py")


def test_quartic_identities_hold_to_round_off() -> None:
    errors = quartic_errors(sets=5)
    assert errors.coefficients < 1e-10
    assert errors.printed_delta < 1e-10
    assert errors.printed_transforms < 1e-9
    assert errors.eigenvalues < 1e-9


def test_a_claim_fails_past_its_threshold() -> None:
    t = np.zeros(2)
    inverse = InverseTransforms(t, t, t, t, 1e-12, 1e-12, 1e-4, 1e-3)
    good = QuarticErrors(1e-14, 1e-14, 1e-13, 1e-13)
    assert quartic_claim(good, inverse, "f.png").passed
    assert not quartic_claim(QuarticErrors(1e-6, 1e-14, 1e-13, 1e-13), inverse, "f.png").passed


def test_sci_is_the_papers_short_notation() -> None:
    assert sci(0.013499999999999998) == "1.35e-2"
    assert sci(6.46e-4) == "6.46e-4"
    assert sci(1e-3) == "1e-3"


def _claim(key: str, passed: bool, figures: list[str]) -> Claim:
    return Claim(
        key=key,
        title=f"title {key}",
        paper="words",
        check="how",
        passed=passed,
        numbers=[("quantity", "1.0")],
        figures=figures,
        notes=["a note"] if passed else [],
    )


def test_report_has_a_summary_and_a_section_per_claim(tmp_path: Path) -> None:
    repro = Reproduction(
        claims=[_claim("one", True, ["one.png"]), _claim("two", False, [])],
        elapsed=2.0,
        assumptions=["sigma assumed"],
    )
    text = render_report(repro)
    assert "1 of 2 claims pass (some FAIL); computed in 2.0 s" in text
    assert "- sigma assumed" in text
    assert "| 1 | [title one](#1-one) | PASS |" in text
    assert "| 2 | [title two](#2-two) | FAIL |" in text
    assert '<a id="2-two"></a>\n## 2. title two: FAIL' in text
    assert "![one](one.png)" in text and "- a note" in text
    path = write_report(repro, tmp_path)
    assert path == tmp_path / "report.md"
    assert path.read_text(encoding="utf-8") == text
    assert text.endswith("\n")
