"""Build the five lidar-esc FMUs (and any wrapper of the same kind) with pythonfmu.

The wrappers are ordinary modules of the ``fmus`` package that import ``fmus.lidar_esc_fmi``
and the ``models`` package. All pythonfmu FMUs in a process share one interpreter and one
``sys.modules``, so inside each FMU (and only there) those names are rewritten to names no
other FMU uses: the wrapper becomes ``<stem>_<hash>``, its plumbing ``<stem>_<hash>_fmi`` and its
model package ``<stem>_<hash>_models``. The hash is taken over exactly the files the FMU
bundles, and the FMU bundles exactly the model modules its wrapper imports (directly or
through other model modules), so training and design code never ships.
"""

from __future__ import annotations

import ast
import hashlib
import re
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODELS = HERE.parent / "models"
PLUMBING = HERE / "lidar_esc_fmi.py"
WRAPPERS = {
    "LidarSensor": HERE / "lidar_esc_sensor.py",
    "EIClassifier": HERE / "lidar_esc_ei.py",
    "ModelGuidedESC": HERE / "lidar_esc_esc.py",
    "SpeedController": HERE / "lidar_esc_pid.py",
    "Carrier": HERE / "lidar_esc_carrier.py",
}
# Model modules that read files of models/data at run time (the EI network's weights, the
# optimum maps).
DATA_USERS = {"ei_classifier", "optimum_maps"}
_FMI_IMPORT = re.compile(r"\bfmus\.lidar_esc_fmi\b")
_MODELS_IMPORT = re.compile(r"^(\s*)(from|import) models(\.|\b)", re.M)


def _imports(path: Path) -> set[str]:
    """Absolute module names a source file imports, outside ``if TYPE_CHECKING:`` blocks;
    ``from models import x`` counts as ``models.x``."""
    found: set[str] = set()

    def visit(node) -> None:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(), str(path)))
    return found


def model_modules(wrapper: Path) -> list[str]:
    """The model modules (stems of models/*.py) that ``wrapper`` needs, sorted."""
    needed: set[str] = set()
    todo = [wrapper]
    while todo:
        for name in _imports(todo.pop()):
            stem = name.removeprefix("models.")
            if name.startswith("models.") and (MODELS / f"{stem}.py").is_file() \
                    and stem not in needed:
                needed.add(stem)
                todo.append(MODELS / f"{stem}.py")
    return sorted(needed)


def bundled_files(wrapper: Path) -> list[Path]:
    """Every source and data file the wrapper's FMU carries (besides pythonfmu itself)."""
    modules = model_modules(wrapper)
    files = [wrapper, PLUMBING, MODELS / "__init__.py", *(MODELS / f"{m}.py" for m in modules)]
    if DATA_USERS & set(modules):
        files += sorted((MODELS / "data").glob("*.json"))
    return files


def source_hash(wrapper: Path, fmi_version: int = 2) -> str:
    """Eight hex digits over what the FMU bundles and how it is built."""
    h = hashlib.sha256(f"fmi{fmi_version}".encode())
    for path in [*bundled_files(wrapper), Path(__file__), HERE / "metadata.py"]:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:8]


def _rewrite(text: str, package: str, fmi: str) -> str:
    text = _MODELS_IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)} {package}{m.group(3)}", text)
    return _FMI_IMPORT.sub(fmi, text)


def _stage(tmp: Path, wrapper: Path, tag: str, fmi_version: int) -> tuple[Path, list[Path]]:
    """Copy one FMU's sources under its own names; returns (script, project files)."""
    stem = f"{wrapper.stem}_{tag}"
    package, fmi = f"{stem}_models", f"{stem}_fmi"
    target = tmp / package
    (target / "data").mkdir(parents=True)
    for src in bundled_files(wrapper)[2:]:
        dest = target / src.relative_to(MODELS)
        text = src.read_text()
        dest.write_text(_rewrite(text, package, fmi) if src.suffix == ".py" else text)
    if not any((target / "data").iterdir()):
        (target / "data").rmdir()
    script = tmp / f"{stem}.py"
    text = _rewrite(wrapper.read_text(), package, fmi)
    if fmi_version == 3:
        # pythonfmu3's builder finds the slave class by a base named Fmi3Slave in its source.
        text = re.sub(r"^class (\w+)\(LidarEscSlave\):", r"class \1(LidarEscSlave, Fmi3Slave):",
                      text, flags=re.M)
        text = text.replace("\nclass ", "\nfrom pythonfmu3 import Fmi3Slave\n\n\nclass ", 1)
    script.write_text(text)
    plumbing = tmp / f"{fmi}.py"
    text = PLUMBING.read_text()
    text = re.sub(r'^MODELS_PACKAGE = "models"$', f'MODELS_PACKAGE = "{package}"', text,
                  count=1, flags=re.M)
    if fmi_version == 3:
        text = re.sub(r"^FMI_VERSION = 2$", "FMI_VERSION = 3", text, count=1, flags=re.M)
    plumbing.write_text(text)
    requirements = tmp / "requirements.txt"
    requirements.write_text(f"{_runtime_requirement()}\n")
    return script, [target, plumbing, requirements]


def _up_to_date(fmu: Path, slave_module: str) -> bool:
    """True if ``fmu`` was built from the current sources (its slave module carries the tag)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read("resources/slavemodule.txt").decode() == slave_module
    except (OSError, KeyError, zipfile.BadZipFile):
        return False


def _runtime_requirement() -> str:
    return re.search(r'^RUNTIME_REQUIREMENT = "([^"]+)"', PLUMBING.read_text(), re.M).group(1)


class BuildError(ValueError):
    """A wrapper that cannot be built into an FMU: bad input, with pythonfmu's reason."""


def build_fmu(wrapper: str | Path, dest: str | Path, name: str | None = None,
              force: bool = False, fmi_version: int = 2) -> Path:
    """Build one wrapper into ``dest/<name>.fmu`` (default name: the slave class's): a module
    whose slave class derives from ``LidarEscSlave`` with our bundling (unless it is up to
    date), any other pythonfmu slave class as pythonfmu's own builder builds it
    (``build_plain``)."""
    wrapper = Path(wrapper).resolve()
    if not _uses_our_base(wrapper):
        return build_plain(wrapper, dest, fmi_version)
    if fmi_version == 3:
        from pythonfmu3.builder import FmuBuilder
        state = {"canGetAndSetFMUState": True, "canSerializeFMUState": True}
    else:
        from pythonfmu.builder import FmuBuilder
        state = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
    wrapper, dest = Path(wrapper).resolve(), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    tag = source_hash(wrapper, fmi_version)
    with tempfile.TemporaryDirectory(prefix="lidar_esc_build_") as tmp:
        script, project_files = _stage(Path(tmp), wrapper, tag, fmi_version)
        name = name or _slave_class(script)
        target = dest / f"{name}.fmu"
        if not force and _up_to_date(target, script.stem):
            return target
        sys.path.insert(0, tmp)
        try:
            built = FmuBuilder.build_FMU(  # pythonfmu3 wants the folder
                script, dest=target if fmi_version == 2 else dest,
                project_files=project_files, **state)
        finally:
            sys.path.remove(tmp)
            for mod in [m for m in sys.modules if tag in m]:
                del sys.modules[mod]
    if built != target:
        built.replace(target)
    return target


def _uses_our_base(wrapper: Path) -> bool:
    """Whether a class of the module derives from LidarEscSlave (by its name, as our staging
    rewrites it)."""
    return _derives(wrapper, {"LidarEscSlave"})


def _derives(wrapper: Path, bases: set[str]) -> bool:
    """Whether a top-level class of the module names one of ``bases`` as a base."""
    try:
        tree = ast.parse(wrapper.read_text(encoding="utf-8"), str(wrapper))
    except (OSError, UnicodeDecodeError, SyntaxError, ValueError) as exc:
        raise BuildError(f"{wrapper}: cannot be read as a Python module ({exc})") from None
    return any(isinstance(node, ast.ClassDef) and any(
        getattr(b, "id", getattr(b, "attr", None)) in bases for b in node.bases)
        for node in tree.body)


def build_plain(wrapper: Path, dest: str | Path, fmi_version: int = 2) -> Path:
    """A pythonfmu slave class (``Fmi2Slave``; ``Fmi3Slave`` with ``fmi_version`` 3) built as
    ``pythonfmu build -f wrapper`` builds it: the module alone, named after the class. Any
    reason pythonfmu cannot build it (no such class, a module that fails to import) is a
    BuildError."""
    base, package = ("Fmi3Slave", "pythonfmu3") if fmi_version == 3 else ("Fmi2Slave", "pythonfmu")
    builder = __import__(f"{package}.builder", fromlist=["FmuBuilder"]).FmuBuilder
    if fmi_version == 3 and not _derives(wrapper, {"Fmi3Slave", "Fmi3SlaveBase"}):
        # pythonfmu3's builder finds the class by a base of that name in the source.
        raise BuildError(f"{wrapper}: no class derives from pythonfmu3's Fmi3Slave, which "
                         "--fmi-version 3 builds (an Fmi2Slave class builds without it)")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    before = set(sys.path)
    try:
        return Path(builder.build_FMU(wrapper, dest=dest))
    except Exception as exc:  # noqa: BLE001 - the user's module may raise anything on import
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise BuildError(f"{wrapper}: {package} cannot build it ({type(exc).__name__}: "
                         f"{text[:200]}); it needs a class derived from {package}'s {base}, "
                         "or from fmus.lidar_esc_fmi.LidarEscSlave") from None
    finally:
        sys.path[:] = [p for p in sys.path if p in before]  # the builder adds the folder


def _slave_class(script: Path) -> str:
    """The name of the class in ``script`` that derives from LidarEscSlave."""
    tree = ast.parse(script.read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and any(
                getattr(b, "id", None) == "LidarEscSlave" for b in node.bases):
            return node.name
    raise ValueError(f"{script}: no class derives from LidarEscSlave")


def build_fmus(dest: str | Path = "build/fmus", force: bool = False,
               fmi_version: int = 2) -> dict[str, Path]:
    """Build every FMU into ``dest`` (skipping those already built from the same sources), as
    FMI 2.0 (pythonfmu) or FMI 3.0 (pythonfmu3) co-simulation FMUs from the same wrappers."""
    return {name: build_fmu(wrapper, dest, name, force, fmi_version)
            for name, wrapper in WRAPPERS.items()}


if __name__ == "__main__":
    for name, path in build_fmus(sys.argv[1] if len(sys.argv) > 1 else "build/fmus").items():
        print(f"{name}: {path}")
