"""The layers: cosim (the generic master) knows no LiDAR, models knows no FMI or master."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "cosim": {"models", "fmus", "lidar_esc"},
    "models": {"cosim", "fmus", "lidar_esc", "fmpy", "pythonfmu"},
}


def imported_packages(path: Path) -> set[str]:
    """Top-level packages imported anywhere in a file (function-level imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    bad = {str(p.relative_to(REPO)): sorted(imported_packages(p) & FORBIDDEN[layer])
           for p in (REPO / layer).rglob("*.py")}
    assert not {k: v for k, v in bad.items() if v}


def test_the_check_sees_a_function_level_import(tmp_path):
    sample = tmp_path / "x.py"
    sample.write_text("def f():\n    from models.sensor import LidarSensor\n")
    assert "models" in imported_packages(sample)
