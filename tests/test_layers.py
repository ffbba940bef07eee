"""The layers: cosim (the generic master) knows no LiDAR, models knows no FMI or master, and
the FMU wrappers know neither the master nor the application; the application's modules
import one another in no circle."""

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


def module_imports(root: Path, package: str) -> dict[str, set[str]]:
    """The package's import graph: each module's name to the package's modules it imports,
    at the top or inside functions (relative imports resolved; ``from p import m`` names the
    module p.m when there is one, else p); an ``if TYPE_CHECKING:`` block's imports, which
    never run, are not arrows."""
    files = {".".join(p.relative_to(root).with_suffix("").parts).removesuffix(".__init__"): p
             for p in (root / package).rglob("*.py")}
    graph = {}
    for name, path in files.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        tree = ast.parse(path.read_text(), str(path))
        skipped = _typing_only(tree)
        for node in (n for n in ast.walk(tree) if id(n) not in skipped):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[: len(here.split(".")) - node.level + 1]
                    base = ".".join([*up, *([base] if base else [])])
                found |= {f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                          for a in node.names}
            elif isinstance(node, ast.Call) and node.args and isinstance(
                    node.args[0], ast.Constant) and getattr(
                    node.func, "attr", getattr(node.func, "id", None)) in DYNAMIC:
                found.add(str(node.args[0].value))
        graph[name] = {m for m in found if m in files and m != name}
    return graph


def _typing_only(tree: ast.AST) -> set[int]:
    """The nodes inside ``if TYPE_CHECKING:`` blocks (by id)."""
    return {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
            and getattr(block.test, "id", getattr(block.test, "attr", None)) == "TYPE_CHECKING"
            for stmt in block.body for n in ast.walk(stmt)}


def import_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One circle of imports (its modules in order, the first again at the end), or []."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str]:
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return [*path[path.index(n):], n]
            if n not in state and (cycle := visit(n)):
                return cycle
        state[m] = 2
        path.pop()
        return []

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return []


@pytest.mark.parametrize("package, importer, imported", [
    ("cosim", "cosim.names", "cosim.contracts"),
    ("lidar_esc", "lidar_esc.cli", "lidar_esc.replot"),
])
def test_a_package_has_no_import_circle(package, importer, imported):
    graph = module_imports(REPO, package)
    assert imported in graph[importer]  # imported inside a function
    assert import_cycle(graph) == []


def test_the_circle_check_sees_a_circle_through_a_function_level_import(tmp_path):
    pkg = tmp_path / "app"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from app.sub import b\n")
    (pkg / "sub" / "b.py").write_text("from . import c\n")
    (pkg / "sub" / "c.py").write_text("def f():\n    from ..a import f\n")
    graph = module_imports(tmp_path, "app")
    assert graph["app.sub.c"] == {"app.a"}
    assert import_cycle(graph) == ["app.a", "app.sub.b", "app.sub.c", "app.a"]
    (pkg / "sub" / "c.py").write_text("def f():\n    import app.sub\n")
    assert import_cycle(module_imports(tmp_path, "app")) == []
    (pkg / "sub" / "c.py").write_text("import typing\nif typing.TYPE_CHECKING:\n"
                                      "    from app.a import f\n")
    assert import_cycle(module_imports(tmp_path, "app")) == []  # a type only: never imported


def test_no_module_asks_which_kind_a_component_is():
    """What differs between an FMU and an in-process class is its kind's (``spec.kind``):
    no module of the master tells them apart by an absent FMU path."""
    asks = {str(p.relative_to(REPO)): n for p in (REPO / "cosim").rglob("*.py")
            if (n := len(re.findall(r"\.fmu is (?:not )?None", p.read_text())))}
    assert asks == {}
