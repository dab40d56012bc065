"""``nutation-sim bag info`` and ``bag recover``: JSON keys, exit codes, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from nutation_sim.cli.main import main


def test_info_json(string_bag: Callable[..., Any], capsys: pytest.CaptureFixture[str]) -> None:
    bag, _ = string_bag(120)
    assert main(["bag", "info", str(bag), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["message_count"] == 120
    assert info["duration"] == pytest.approx(0.119)
    assert info["topics"][0]["name"] == "/chatter"
    assert {"name", "type", "message_count"} <= set(info["topics"][0])
    assert info["truncated"] is False and info["bag_state"] == "complete"


def test_info_table_of_a_fixture(fixtures_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", str(fixtures_dir / "wbag")]) == 0
    out = capsys.readouterr().out
    assert "Messages:       6074" in out and "wbag_4.mcap" in out and "AAA" in out


def test_truncated_bag_is_reported_then_recovered(
    string_bag: Callable[..., Any], capsys: pytest.CaptureFixture[str]
) -> None:
    bag, _ = string_bag(300)
    mcap = bag / "strings_0.mcap"
    with mcap.open("r+b") as f:
        f.truncate(mcap.stat().st_size // 2)
    assert main(["bag", "info", str(bag)]) == 1
    out = capsys.readouterr().out
    assert "TRUNCATED" in out and "bag recover" in out
    assert main(["bag", "info", str(bag), "--json"]) == 1
    info = json.loads(capsys.readouterr().out)
    assert info["truncated"] is True and 0 < info["message_count"] < 300
    assert main(["bag", "recover", str(bag), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["messages_recovered"] == info["message_count"]
    assert report["files"][0]["status"] == "rewritten"
    assert main(["bag", "info", str(bag), "--verify"]) == 0
    assert main(["bag", "recover", str(bag)]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_errors_are_one_line_exit_2(tmp_path: Path, string_bag: Callable[..., Any]) -> None:
    bag, _ = string_bag(10)
    (bag / "metadata.yaml").write_text(
        (bag / "metadata.yaml").read_text().replace("identifier: mcap", "identifier: sqlite3")
    )
    env = dict(os.environ)
    src = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "nutation_sim"
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    for args, needle in (
        (["info", str(tmp_path / "missing")], "does not exist"),
        (["info", str(bag)], "sqlite3"),
        (["recover", str(tmp_path / "missing")], "does not exist"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "nutation_sim", "bag", *args],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0]
        assert lines[0].startswith("nutation-sim bag: error:")
