"""``compare``, ``fit`` and ``bag info`` on a fleet's bag: ``--namespace`` picks one
vehicle; without it a bag of several vehicles is refused with the list of its
namespaces, and a bag of one works as it always has.

The fleet's bag is made as the fleet's recorder makes it: two simulated vehicles
(``simulate --namespace``) of different dampers in one bag, with the run info of the
first one only (the recorder stores the first DecayPrediction it receives).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nutation_sim.bag import BagReader, BagWriter, read_run_info, write_run_info
from nutation_sim.cli import main as cli_main
from nutation_sim.config.paramfile import load_parameters
from nutation_sim.core import predict

SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"
SPIN_TABLE = SRC / "config" / "spin_table.yaml"
#: The second vehicle's damping [N s/m] (lambda = 0.30): its own t_hat.
SC2_DAMPING = 3.0


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_main, "SUBCOMMAND_MODULES", ("simulate", "compare", "fit", "bag"))
        code = cli_main.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _simulate(path: Path, namespace: str, *extra: str) -> Path:
    argv = ["simulate", "--params", str(SPIN_TABLE), "--duration", "8", "--rate", "100"]
    argv += ["--namespace", namespace, "--out", str(path), *extra]
    assert cli_main.main(argv) == 0
    return path


def _merge(out: Path, first: Path, *others: Path) -> Path:
    """One bag of every topic of ``first`` and ``others``, with ``first``'s run info."""
    messages = []
    with BagWriter(out) as writer:
        for source in (first, *others):
            with BagReader(source) as reader:
                for topic in reader.topics:
                    writer.add_topic(topic.name, topic.type, qos=list(topic.offered_qos_profiles))
                messages += [(m.log_time_ns, m.topic, m.data) for m in reader.messages()]
        for log_time, topic, data in sorted(messages, key=lambda m: m[0]):
            writer.write(topic, data, log_time, log_time)
        with BagReader(first) as reader:
            info = read_run_info(reader)
        assert info is not None
        write_run_info(writer, info.parameters, info.prediction)
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fleet_bags")
    sc1 = _simulate(root / "sc1", "sc1", "--initial-r", "0.3")
    sc2 = _simulate(root / "sc2", "sc2", "--initial-r", "0.2", "--slider-damping", str(SC2_DAMPING))
    return {"fleet": _merge(root / "fleet", sc1, sc2), "single": sc1}


def _predicted(damping: float | None) -> float:
    params, model, _ = load_parameters(SPIN_TABLE)
    if damping is not None:
        params = params.replace(slider_damping=damping)
    t_hat = predict(params, model=model).t_hat
    assert t_hat is not None
    return t_hat


def _one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, err)


@pytest.mark.parametrize("namespace", ["/sc2", "sc2", "/sc2/"])
def test_compare_picks_the_vehicle_and_its_own_prediction(
    bags: dict[str, Path], namespace: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(
        ["compare", str(bags["fleet"]), "--namespace", namespace, "--json"], capsys
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["topic"] == "/sc2/damper_state"
    # Its own DecayPrediction, not the run info, which is sc1's.
    assert d["parameters_source"] == "DecayPrediction message"
    assert d["analytic"]["t_hat"] == pytest.approx(_predicted(SC2_DAMPING), rel=1e-12)
    assert d["within_interval"] is True


def test_compare_of_each_vehicle_gives_different_predictions(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    found = {}
    for ns, topic in (("/sc1", "damper_state"), ("/sc2", "imu")):
        argv = ["compare", str(bags["fleet"]), "--namespace", ns, "--topic", topic, "--json"]
        code, out, err = run(argv, capsys)
        assert code == 0, err
        d = json.loads(out)
        assert d["topic"] == f"{ns}/{topic}"
        found[ns] = d["analytic"]["t_hat"]
    assert found["/sc1"] == pytest.approx(_predicted(None), rel=1e-12)
    assert found["/sc2"] == pytest.approx(_predicted(SC2_DAMPING), rel=1e-12)
    # An absolute topic names its vehicle by itself.
    code, out, err = run(["compare", str(bags["fleet"]), "--topic", "/sc2/imu", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["analytic"]["t_hat"] == pytest.approx(found["/sc2"], rel=1e-12)


def test_compare_without_a_namespace_lists_the_vehicles(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["compare", str(bags["fleet"])], capsys)
    _one_line_error(code, err, "2 vehicles (/sc1, /sc2)", "--namespace")
    code, _, err = run(["compare", str(bags["fleet"]), "--namespace", "/sc9"], capsys)
    _one_line_error(code, err, "no topic in namespace /sc9", "/sc1, /sc2")
    code, _, err = run(["compare", str(bags["fleet"]), "--topic", "imu"], capsys)
    _one_line_error(code, err, "no topic 'imu'", "/sc1, /sc2", "--namespace")
    code, _, err = run(
        ["compare", str(bags["fleet"]), "--namespace", "/sc1", "--topic", "/sc2/imu"], capsys
    )
    _one_line_error(code, err, "/sc2/imu is not in namespace /sc1")


def test_fit_picks_the_vehicle(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["fit", "--bag", str(bags["fleet"]), "--namespace", "/sc2", "--skip-transient", "1.5"]
    code, out, err = run([*argv, "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["t_hat"] == pytest.approx(_predicted(SC2_DAMPING), rel=1e-3)
    code, out, err = run([*argv, "--topic", "imu", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["t_hat"] == pytest.approx(_predicted(SC2_DAMPING), rel=1e-2)
    code, _, err = run(["fit", "--bag", str(bags["fleet"])], capsys)
    _one_line_error(code, err, "--topic", "--namespace", "2 vehicles: /sc1, /sc2")
    code, _, err = run(["fit", "--bag", str(bags["fleet"]), "--topic", "damper_state"], capsys)
    _one_line_error(code, err, "/sc1, /sc2", "--namespace")


def test_bag_info_lists_the_vehicles_and_shows_one(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    fleet = str(bags["fleet"])
    code, out, err = run(["bag", "info", fleet], capsys)
    assert code == 0, err
    assert "Vehicles:       2 (/sc1, /sc2)" in out and "--namespace" in out
    assert "Run parameters" not in out  # one unknown vehicle's: not shown as the bag's
    code, out, err = run(["bag", "info", fleet, "--json"], capsys)
    d = json.loads(out)
    assert d["vehicles"] == ["/sc1", "/sc2"] and d["namespace"] is None
    assert d["run_parameters"] is None
    code, out, err = run(["bag", "info", fleet, "--namespace", "sc2", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["namespace"] == "/sc2"
    assert d["topics"] and all(t["name"].startswith("/sc2/") for t in d["topics"])
    assert d["message_count"] == sum(t["message_count"] for t in d["topics"])
    assert d["run_parameters"]["slider.damping"] == SC2_DAMPING
    code, out, err = run(["bag", "info", fleet, "--namespace", "/sc2"], capsys)
    assert "Vehicle:        /sc2 of /sc1, /sc2" in out
    code, _, err = run(["bag", "info", fleet, "--namespace", "/sc3"], capsys)
    _one_line_error(code, err, "no vehicle in namespace /sc3", "/sc1, /sc2")


def test_a_bag_of_one_vehicle_works_as_before(
    bags: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    single = str(bags["single"])
    results = []
    for extra in ([], ["--namespace", "/sc1"]):
        code, out, err = run(["compare", single, "--json", *extra], capsys)
        assert code == 0, err
        d = json.loads(out)
        assert d["parameters_source"].startswith("run info")
        results.append(d["analytic"]["t_hat"])
    assert results[0] == results[1] == pytest.approx(_predicted(None), rel=1e-12)
    code, out, err = run(["bag", "info", single], capsys)
    assert code == 0 and "Vehicles:" not in out and "Run parameters" in out
    code, out, err = run(["fit", "--bag", single, "--namespace", "/sc1", "--json"], capsys)
    assert code == 0, err
