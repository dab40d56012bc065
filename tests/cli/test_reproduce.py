"""``nutation-sim reproduce``: every claim of the paper passes and the report is complete."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from nutation_sim.cli import main as cli_main

PNG = b"\x89PNG\r\n\x1a\n"


def test_reproduce_writes_a_passing_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "paper"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_main, "SUBCOMMAND_MODULES", ("reproduce",))
        code = cli_main.main(["reproduce", "--out", str(out)])
    stdout, stderr = capsys.readouterr()
    assert code == 0, stdout + stderr
    report = (out / "report.md").read_text()
    results = re.findall(r"^## \d+\. .*: (PASS|FAIL)$", report, flags=re.MULTILINE)
    assert len(results) >= 8
    assert set(results) == {"PASS"}
    assert "FAIL" not in stdout
    for key in ("quartic", "design_curves", "unstable", "spin_table", "spin_axis", "models"):
        assert f"-{key}" in report
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert figures
    for name in set(figures):
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000
    assert "sigma = Ix/Iy = 1.2" in report  # the assumption is stated
