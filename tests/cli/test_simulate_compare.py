"""``nutation-sim simulate`` then ``compare`` (and ``fit --bag``), end to end through the CLI."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from nutation_sim.bag import BagReader, read_run_info
from nutation_sim.cli import main as cli_main
from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import predict
from nutation_sim.suite import read_body_rates, read_damper_states, read_rates, read_stored_run

SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"
SPIN_TABLE = SRC / "config" / "spin_table.yaml"
MINE = ("predict", "simulate", "compare", "fit", "sweep", "tune", "reproduce")
PNG = b"\x89PNG\r\n\x1a\n"


def run(argv: list[str], capsys: pytest.CaptureFixture[str] | None = None) -> tuple[int, str, str]:
    """main() in-process with only the subcommands under test registered."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_main, "SUBCOMMAND_MODULES", MINE)
        code = cli_main.main(argv)
    if capsys is None:
        return code, "", ""
    out, err = capsys.readouterr()
    return code, out, err


def simulate_bag(path: Path, *extra: str) -> Path:
    argv = [
        "simulate",
        "--params",
        str(SPIN_TABLE),
        "--initial-r",
        "0",
        "--impulse",
        "1:0,0,0.12",
        "--duration",
        "9",
        "--rate",
        "100",
        "--out",
        str(path),
        *extra,
    ]
    assert run(argv)[0] == 0
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    root = tmp_path_factory.mktemp("bags")
    made = {
        model: simulate_bag(
            root / model, "--model", model, "--gyro-noise-density", "0.002", "--seed", "3"
        )
        for model in ("paper", "coupled")
    }
    made["namespaced"] = simulate_bag(root / "ns", "--namespace", "sat1")
    yield made


def one_line_error(code: int, err: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error" in lines[0]


def test_simulate_summary_and_layout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "run"
    code, out, err = run(
        [
            "simulate",
            "--params",
            str(SPIN_TABLE),
            "--duration",
            "2",
            "--rate",
            "50",
            "--out",
            str(bag),
        ],
        capsys,
    )
    assert code == 0, err
    assert "101 samples" in out and str(bag) in out and "4.21699 s predicted" in out
    with BagReader(bag) as reader:
        topics = {t.name: t for t in reader.topics}
        assert topics["/damper_state"].type == "nutation_msgs/msg/DamperState"
        assert topics["/imu"].type == "sensor_msgs/msg/Imu"
        assert topics["/decay_prediction"].type == "nutation_msgs/msg/DecayPrediction"
        assert topics["/damper_state"].message_count == topics["/imu"].message_count == 101
        assert topics["/decay_prediction"].message_count == 1
        (qos,) = topics["/decay_prediction"].offered_qos_profiles
        assert (qos.durability, qos.reliability, qos.depth) == ("transient_local", "reliable", 1)
        for rec in reader.records(["/damper_state", "/decay_prediction"]):
            msg = reader.deserialize(rec.type, rec.data)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert rec.log_time_ns == rec.publish_time_ns == stamp
        info = read_run_info(reader)
    assert info is not None
    params, model, initial = load_parameters(SPIN_TABLE)
    assert info.parameters["model"] == "paper"
    assert info.parameters["initial.r"] == pytest.approx(0.3)
    for key, value in params.to_dict().items():
        assert info.parameters[key] == value
    assert info.prediction["t_hat"] == pytest.approx(predict(params, model, 0.3).t_hat)
    stored = read_stored_run(bag)
    assert stored is not None and stored.parameters == params and stored.initial == initial


def test_simulate_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "simulate",
        "--params",
        str(SPIN_TABLE),
        "--duration",
        "0.5",
        "--out",
        str(tmp_path / "b"),
    ]
    assert run(argv, capsys)[0] == 0
    code, _, err = run(argv, capsys)
    one_line_error(code, err)
    assert run([*argv, "--overwrite"], capsys)[0] == 0


@pytest.mark.parametrize("model", ["paper", "coupled"])
def test_compare_agrees_with_analytic(
    model: str, bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    # Noisy gyro: the interval is statistical and must hold the analytic t_hat.
    code, out, err = run(["compare", str(bags[model]), "--topic", "imu", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["model"] == model and d["analytic"]["model"] == model
    assert d["analytic"]["other_model"]["model"] == ("coupled" if model == "paper" else "paper")
    assert d["within_interval"] is True
    lo, hi = d["measured"]["t_hat_interval"]
    assert lo <= d["analytic"]["t_hat"] <= hi
    assert abs(d["relative_error"]) < 0.1
    assert d["window"]["start"] == pytest.approx(1.0)
    for key in ("t_hat", "t_hat_interval", "alpha", "alpha_std"):
        assert key in d["measured"]
    assert set(d["approx"]) == {"t_hat", "y_max"}
    # Noise-free truth: the fit is limited only by nonlinearity (r0 = 0.3 rad/s).
    code, out, _ = run(["compare", str(bags[model]), "--json"], capsys)
    d = json.loads(out)
    assert d["topic"] == "/damper_state"
    assert abs(d["relative_error"]) < 5e-3
    assert d["y_max"]["measured"] == pytest.approx(d["y_max"]["linear"], rel=0.02)
    offset = d["spin_axis_offset"]
    assert offset["measured"] == pytest.approx(offset["paper"], rel=0.03)
    assert offset["measured"] == pytest.approx(offset["exact"], rel=0.01)


def test_compare_plots_and_report(
    bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    figs, report = tmp_path / "figs", tmp_path / "rep" / "compare.md"
    code, out, err = run(
        ["compare", str(bags["paper"]), "--plot", str(figs), "--report", str(report)], capsys
    )
    assert code == 0, err
    for name in ("rates.png", "slider.png", "spin_axis.png"):
        data = (figs / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000
        assert name in report.read_text()
    for label in ("t_hat (to 10 %)", "y_max", "spin-axis final offset", "paper's F/2"):
        assert label in out


def test_bag_without_run_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from nutation_sim.core import InitialState, simulate
    from nutation_sim.suite.writer import SuiteBagWriter

    params, model, _ = load_parameters(SPIN_TABLE)
    traj = simulate(params, model, InitialState(r=0.3), duration=6.0, rate=100.0)
    bag = tmp_path / "plain"
    with SuiteBagWriter(bag) as writer:
        writer.write_trajectory(traj)
    assert read_stored_run(bag) is None
    code, _, err = run(["compare", str(bag)], capsys)
    one_line_error(code, err)
    assert "--params" in err
    code, out, err = run(["compare", str(bag), "--params", str(SPIN_TABLE), "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["parameters_source"].startswith("file")
    assert abs(d["relative_error"]) < 5e-3


def test_wall_clock_stamps(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A recorder stamping with the wall clock: times are taken from the first sample.
    import dataclasses

    from nutation_sim.core import InitialState, simulate
    from nutation_sim.suite.writer import write_trajectory_bag

    params, model, _ = load_parameters(SPIN_TABLE)
    initial = InitialState(r=0.3)
    traj = simulate(params, model, initial, duration=8.0, rate=100.0)
    shifted = dataclasses.replace(traj, t=traj.t + 1.7e9)
    bag = tmp_path / "wall"
    write_trajectory_bag(bag, shifted, predict(params, model, 0.3), initial)
    json_file = tmp_path / "c.json"
    code, out, err = run(["compare", str(bag), "--json-out", str(json_file)], capsys)
    assert code == 0, err
    assert "t_hat (to 10 %)" in out
    d = json.loads(json_file.read_text())
    assert d["window"]["time_origin"] == pytest.approx(1.7e9)
    assert d["window"]["start"] == 0.0
    assert abs(d["relative_error"]) < 1e-3


def test_namespaced_topics(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["compare", str(bags["namespaced"]), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["topic"] == "/sat1/damper_state"
    code, out, _ = run(
        ["compare", str(bags["namespaced"]), "--topic", "/sat1/imu", "--json"], capsys
    )
    assert code == 0 and json.loads(out)["topic_type"] == "sensor_msgs/msg/Imu"
    code, _, err = run(["compare", str(bags["namespaced"]), "--topic", "/nope"], capsys)
    one_line_error(code, err)
    assert "/sat1/damper_state" in err
    code, _, err = run(
        ["compare", str(bags["namespaced"]), "--topic", "/sat1/decay_prediction"], capsys
    )
    one_line_error(code, err)


def test_reader_drops_duplicates_and_non_finite(tmp_path: Path) -> None:
    from nutation_sim.suite.writer import SuiteBagWriter

    bag = tmp_path / "messy"
    stamps = [0, 10, 10, 20, 30, 40, 5]  # one duplicate, one out of order
    with SuiteBagWriter(bag) as writer:
        for i, ns in enumerate(stamps):
            r = math.nan if i == 4 else 0.1 * i
            data = writer.messages.damper_state(
                ns * 1_000_000,
                model="paper",
                rates=(3.0, 0.0, r),
                y=0.0,
                y_dot=0.0,
                quaternion=(0, 0, 0, 1),
                spin_axis=(1, 0, 0),
                nutation_angle=0.0,
                spin_axis_offset=0.0,
                energy=1.0,
                angular_momentum=1.0,
                angular_momentum_body=(1, 0, 0),
            )
            writer.writer.write(writer.topic("damper_state"), data, i, i)
    states = read_damper_states(bag)
    assert states.total == 7 and states.duplicates == 1 and states.non_finite == 1
    assert np.all(np.diff(states.t) > 0)
    assert states.t.tolist() == pytest.approx([0.0, 0.005, 0.01, 0.02, 0.04])
    t, p, _, r = read_body_rates(bag)
    assert t.size == 5 and np.all(p == 3.0)
    assert r[-1] == pytest.approx(0.5)
    assert read_rates(bag).topic == "/damper_state"


def test_fit_reads_a_simulated_bag(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["fit", "--bag", str(bags["paper"]), "--topic", "/damper_state", "--start", "3.1"]
    code, out, err = run([*argv, "--modes", "2", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["t_hat"] == pytest.approx(4.217, rel=0.01)


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "/nonexistent/bag"],
        ["compare", "BAG", "--skip-transient", "nan"],
        ["compare", "BAG", "--params", "/nonexistent.yaml"],
        ["simulate", "--params", str(SPIN_TABLE), "--duration", "nan", "--out", "OUT"],
        ["simulate", "--params", str(SPIN_TABLE), "--initial-r", "nan", "--out", "OUT"],
        ["simulate", "--params", str(SPIN_TABLE), "--rate", "-5", "--out", "OUT"],
        ["simulate", "--params", str(SPIN_TABLE), "--impulse", "1:0,0", "--out", "OUT"],
        ["simulate", "--params", str(SPIN_TABLE), "--impulse", "20:0,0,1", "--out", "OUT"],
        ["simulate", "--params", str(SPIN_TABLE), "--impulse", "x:0,0,1", "--out", "OUT"],
        ["simulate", "--spin-rate", "10", "--out", "OUT"],
    ],
)
def test_bad_arguments(
    argv: list[str], bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        str(bags["paper"]) if a == "BAG" else str(tmp_path / "o") if a == "OUT" else a for a in argv
    ]
    code, _, err = run(argv, capsys)
    one_line_error(code, err)
    assert not (tmp_path / "o").exists()


def test_subprocess_compare(bags: dict[str, Path]) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-m", "nutation_sim", "compare", str(bags["coupled"]), "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["model"] == "coupled"


def test_compare_asymmetric_coupled_bag_marks_paper_items_not_applicable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Iz != Iy, coupled model: compare exits 0, paper-only items are
    "not applicable" in the JSON (with the reason), the table and the report."""
    bag = simulate_bag(tmp_path / "asym", "--model", "coupled", "--inertia-transverse-z", "0.45")
    capsys.readouterr()
    report = tmp_path / "report.md"
    for extra in ([], ["--model", "coupled"]):
        code, out, err = run(["compare", str(bag), "--json", *extra], capsys)
        assert code == 0, err
        d = json.loads(out)
        na = d["not_applicable"]
        assert set(na) == {
            "t_hat_approx",
            "y_max_approx",
            "offset_linear",
            "offset_paper",
            "other_model",
        }
        assert all("Iz = Iy" in why for why in na.values())
        assert d["approx"] == {"t_hat": None, "y_max": None}
        assert d["analytic"]["other_model"] is None
        assert d["spin_axis_offset"]["paper"] is None and d["spin_axis_offset"]["linear"] is None
        # The rest of the comparison went on: the coupled prediction is met.
        assert d["measured"]["t_hat"] == pytest.approx(d["analytic"]["t_hat"], rel=0.02)
        assert d["y_max"]["measured"] == pytest.approx(d["y_max"]["linear"], rel=0.02)
    code, out, err = run(["compare", str(bag), "--report", str(report)], capsys)
    assert code == 0, err
    table = {line.split("  ")[0]: line for line in out.splitlines()}
    assert "not applicable" in table["t_hat, paper's F/2"]
    assert "not applicable" in table["t_hat, other model"]
    assert "not applicable paper approx" in table["y_max"]
    assert "not applicable r0/(p+Omega)" in table["spin-axis final offset"]
    assert out.count("Iz = Iy") == 1
    text = report.read_text()
    assert text.count("not applicable") >= 5 and "Iz = Iy" in text


def test_compare_symmetric_bag_has_nothing_not_applicable(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(["compare", str(bags["coupled"]), "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["not_applicable"] == {}
    assert d["approx"]["y_max"] is not None and d["analytic"]["other_model"] is not None
