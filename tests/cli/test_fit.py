"""``nutation-sim fit`` on good and bad CSV files, batch and online, text and JSON."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.cli import main as cli_main

ALPHA, OMEGA = -0.4, 2.3
SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"


@pytest.fixture(autouse=True)
def only_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    # Other subcommands are written concurrently; test fit through the real main alone.
    monkeypatch.setattr(cli_main, "SUBCOMMAND_MODULES", ("fit",))


def _write(path: Path, header: str, rows: np.ndarray) -> Path:
    lines = [header] + [",".join(f"{v:.12g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def good_csv(tmp_path: Path) -> Path:
    rng = np.random.default_rng(50)
    t = np.arange(600) * 0.01
    z = 0.05 * np.exp(0.3j + (ALPHA + 1j * OMEGA) * t)
    q = z.real + 1e-3 * rng.standard_normal(t.size)
    r = z.imag + 1e-3 * rng.standard_normal(t.size)
    p = np.full(t.size, 11.5)
    extra = np.zeros(t.size)
    return _write(tmp_path / "good.csv", "extra, t ,p,q,r", np.column_stack([extra, t, p, q, r]))


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli_main.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_text_output(good_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(["fit", str(good_csv)], capsys)
    assert code == 0, err
    for label in ("alpha", "nutation frequency", "t_hat", "95 % interval", "samples"):
        assert label in out
    assert "600" in out


def test_json_output(good_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(["fit", str(good_csv), "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    for key in ("alpha", "alpha_std", "nutation_frequency", "t_hat", "t_hat_interval", "samples"):
        assert key in d
    assert d["method"] == "matrix_pencil+nls"
    assert d["status"] == "CONVERGED" and d["converged"] is True
    assert abs(d["alpha"] - ALPHA) < 4.5 * d["alpha_std"]
    assert d["t_hat"] == pytest.approx(math.log(10) / -d["alpha"])
    lo, hi = d["t_hat_interval"]
    assert lo < d["t_hat"] < hi
    assert d["samples"] == 600


def test_online_reports_first_convergence(
    good_csv: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _run(["fit", str(good_csv), "--online", "--json"], capsys)
    assert code == 0
    d = json.loads(out)
    assert d["method"] == "ekf"
    first = d["first_converged"]
    assert first is not None
    assert 0.0 < first["elapsed"] < 6.0
    assert first["periods"] == pytest.approx(first["elapsed"] * OMEGA / (2 * math.pi), rel=0.01)
    code, out, _ = _run(["fit", str(good_csv), "--online"], capsys)
    assert "first converged" in out and "nutation periods" in out


def test_options(good_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["fit", str(good_csv), "--json", "--start", "1.0", "--end", "4.0"]
    code, out, _ = _run([*argv, "--noise-std", "0.001", "--inertia", "1.2", "1.0", "1.0"], capsys)
    assert code == 0
    d = json.loads(out)
    assert d["samples"] == 301
    assert d["noise_std"] == pytest.approx(0.001)
    # With a p column and the inertia, the online filter gets its prior frequency.
    code, out, _ = _run([*argv, "--online", "--inertia", "1.2", "1.0", "1.0"], capsys)
    assert code == 0
    assert json.loads(out)["nutation_frequency"] == pytest.approx(OMEGA, abs=0.01)


BAD_CASES = {
    "missing_file": (None, "no such file"),
    "missing_column": ("t,q,x\n" + "".join(f"{i * 0.01},0.1,0.2\n" for i in range(20)), "r"),
    "nan_row": (
        "t,q,r\n" + "".join(f"{i * 0.01},{'nan' if i == 7 else 0.1},0.2\n" for i in range(20)),
        "line 9",
    ),
    "not_a_number": ("t,q,r\n0,0.1,abc\n", "not a number"),
    "too_few": ("t,q,r\n0,0.1,0.2\n0.01,0.1,0.2\n", "at least"),
    "non_monotonic": (
        "t,q,r\n" + "".join(f"{t},0.1,0.2\n" for t in [0, 0.01, 0.02, 0.015, *range(1, 20)]),
        "not strictly increasing",
    ),
    "empty": ("", "empty"),
    "binary": (b"\xff\xfe\x00garbage", "UTF-8"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_is_one_line_exit_2(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    content, fragment = BAD_CASES[case]
    path = tmp_path / f"{case}.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    code, out, err = _run(["fit", str(path)], capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("nutation-sim fit: error:")
    assert fragment in lines[0]
    assert "Traceback" not in err


def test_usage_errors(good_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["fit"], capsys)
    assert code == 2 and "either a CSV" in err
    code, _, err = _run(["fit", "--bag", "somewhere"], capsys)
    assert code == 2 and "--topic" in err
    code, _, err = _run(["fit", str(good_csv), "--start", "100"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_bag_input_fails_cleanly_without_the_reader(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # None in sys.modules: the next import of the bag reader raises ImportError.
    monkeypatch.setitem(sys.modules, "nutation_sim.suite.telemetry", None)
    code, _, err = _run(["fit", "--bag", str(tmp_path), "--topic", "/rates"], capsys)
    assert code == 2
    assert "nutation_sim.suite.telemetry" in err and len(err.strip().splitlines()) == 1


def test_process_level_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q\n0,1\n")
    code = (
        "import sys; from nutation_sim.cli import main as m; "
        "m.SUBCOMMAND_MODULES = ('fit',); sys.exit(m.main(sys.argv[1:]))"
    )
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run(
        [sys.executable, "-c", code, "fit", str(bad)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_online_gap_restarts_or_is_bridged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 12 s of the decay with no samples from 4 to 7 s, longer than the nutation period
    # (2 pi / 2.3 = 2.7 s): the online fit restarts after it by default, and is carried
    # across with --bridge-gaps.
    rng = np.random.default_rng(51)
    t = np.arange(1200) * 0.01
    t = t[(t < 4.0) | (t >= 7.0)]
    z = 0.05 * np.exp(0.3j + (-0.15 + 1j * OMEGA) * t)
    noise = 1e-3 * rng.standard_normal((2, t.size))
    rows = np.column_stack([t, np.full(t.size, 11.5), z.real + noise[0], z.imag + noise[1]])
    holed = _write(tmp_path / "holed.csv", "t,p,q,r", rows)
    code, out, err = _run(["fit", str(holed), "--online", "--json"], capsys)
    assert code == 0, err
    restarted = json.loads(out)
    assert restarted["gap_restarts"] == 1 and restarted["gaps_bridged"] == 0
    code, out, err = _run(["fit", str(holed), "--online", "--bridge-gaps", "--json"], capsys)
    assert code == 0, err
    bridged = json.loads(out)
    assert bridged["gap_restarts"] == 0 and bridged["gaps_bridged"] == 1
