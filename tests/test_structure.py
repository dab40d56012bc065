"""The package's shape: layers that import downwards only, short functions, thin
nodes, reference docstrings and one source for the shipped spin-table values."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "ros_ws" / "src" / "nutation_sim" / "nutation_sim"
CONFIG = REPO / "ros_ws" / "src" / "nutation_sim" / "config"

#: Each subpackage's layer: a module may import only from lower layers (or its own
#: subpackage). Same-layer subpackages do not import each other.
LAYERS = {
    "errors": 0,
    "__init__": 0,
    "core": 1,
    "estimation": 2,
    "bag": 2,
    "config": 2,
    "suite": 3,
    "hosts": 3,
    "report": 4,
    "campaign": 5,
    "orchestration": 5,
    "nodes": 6,
    "cli": 7,
    "__main__": 8,
}
#: What may sit at the package root besides the subpackages.
ROOT_MODULES = {"__init__.py", "__main__.py", "errors.py"}
MAX_FUNCTION_LINES = 80
MAX_NODE_MODULE_LINES = 350
#: Values of config/spin_table.yaml that must not be typed out anywhere else.
SPIN_TABLE_LITERALS = ("103.1807922507486", "4.976282763286233", "18.84955592153876")
HISTORY = re.compile(r"issue ?[0-9]|held-out|former|development machine", re.IGNORECASE)


def _modules(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _unit(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imported_units(tree: ast.AST) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "nutation_sim":
                names = [f"nutation_sim.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "nutation_sim" and len(parts) > 1:
                found.add(parts[1])
            elif parts[0] == "nutation_sim":
                found.add("__init__")
    return found


def test_package_root_holds_only_the_entry_points() -> None:
    loose = {p.name for p in PACKAGE.glob("*.py")} - ROOT_MODULES
    assert not loose, f"modules at the package root: {sorted(loose)}"
    units = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert units <= set(LAYERS), f"subpackages without a layer: {sorted(units - set(LAYERS))}"


def test_imports_point_down() -> None:
    upward = []
    for path in _modules(PACKAGE):
        unit = _unit(path)
        for target in _imported_units(ast.parse(path.read_text(encoding="utf-8"))):
            if target == unit or target == "__version__":
                continue
            if LAYERS.get(target, -1) >= LAYERS[unit]:
                upward.append(f"{path.relative_to(PACKAGE)} -> {target}")
    assert not upward, "imports from the same or a higher layer:\n" + "\n".join(upward)


def _long_functions(root: Path) -> list[str]:
    out = []
    for path in _modules(root):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    out.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} {length}")
    return out


@pytest.mark.parametrize("folder", ["package", "benchmarks", "studies"])
def test_functions_are_short(folder: str) -> None:
    root = {"package": PACKAGE, "benchmarks": REPO / "benchmarks", "studies": REPO / "studies"}
    assert not _long_functions(root[folder]), _long_functions(root[folder])


def test_node_modules_are_thin() -> None:
    long = [
        f"{p.name}: {n}"
        for p in _modules(PACKAGE / "nodes")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_NODE_MODULE_LINES
    ]
    assert not long, long


def test_spin_table_values_live_in_config_only() -> None:
    spread = [
        f"{p.relative_to(REPO)}: {value}"
        for p in _modules(PACKAGE) + sorted((PACKAGE.parent / "launch").glob("*"))
        for value in SPIN_TABLE_LITERALS
        if value in p.read_text(encoding="utf-8")
    ]
    assert not spread, spread
    text = (CONFIG / "spin_table.yaml").read_text(encoding="utf-8")
    assert all(value in text for value in SPIN_TABLE_LITERALS)


@pytest.mark.parametrize("folder", ["package", "tests", "benchmarks", "studies"])
def test_code_does_not_narrate_its_history(folder: str) -> None:
    root = {"package": PACKAGE, "tests": REPO / "tests"}.get(folder, REPO / folder)
    hits = [
        f"{p.relative_to(REPO)}:{i}: {line.strip()}"
        for p in _modules(root)
        if p != Path(__file__).resolve()
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if HISTORY.search(line)
    ]
    assert not hits, "\n".join(hits)
