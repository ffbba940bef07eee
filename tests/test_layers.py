"""The layers: cosim (the generic master) knows no LiDAR, models knows no FMI or master, and
the FMU wrappers know neither the master nor the application."""

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "cosim": {"models", "fmus", "lidar_esc"},
    "models": {"cosim", "fmus", "lidar_esc", "fmpy", "pythonfmu"},
    "fmus": {"cosim", "lidar_esc"},
}
DYNAMIC = {"import_module", "__import__"}


def imported_packages(path: Path) -> set[str]:
    """Top-level packages imported anywhere in a file: import statements (function-level ones
    included) and importlib.import_module or __import__ calls with a literal name."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and getattr(node.func, "attr", getattr(node.func, "id", None)) in DYNAMIC:
            out.add(str(node.args[0].value).split(".")[0])
    return out


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    bad = {str(p.relative_to(REPO)): sorted(imported_packages(p) & FORBIDDEN[layer])
           for p in (REPO / layer).rglob("*.py")}
    assert not {k: v for k, v in bad.items() if v}


@pytest.mark.parametrize("code", [
    "def f():\n    from models.sensor import LidarSensor\n",
    "import importlib\nimportlib.import_module('models.sensor')\n",
    "__import__('models.sensor')\n",
])
def test_the_check_sees_every_kind_of_import(tmp_path, code):
    sample = tmp_path / "x.py"
    sample.write_text(code)
    assert "models" in imported_packages(sample)


def test_no_module_asks_which_kind_a_component_is():
    """What differs between an FMU and an in-process class is its kind's (``spec.kind``):
    no module of the master tells them apart by an absent FMU path."""
    asks = {str(p.relative_to(REPO)): n for p in (REPO / "cosim").rglob("*.py")
            if (n := len(re.findall(r"\.fmu is (?:not )?None", p.read_text())))}
    assert asks == {}
