"""Build the five lidar-esc FMUs with pythonfmu.

All pythonfmu FMUs in a process share one interpreter and one ``sys.modules``. So every
top-level module an FMU bundles gets a name no other FMU uses: the model package becomes
``lidar_esc_<type>_<hash>`` (``models`` with its imports rewritten), the wrapper
``lidar_esc_<type>_<hash>`` and the shared plumbing ``lidar_esc_fmi_<hash>``, where the hash is
taken over the sources. Another FMU's ``models``, or an older build of ours, cannot shadow them.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODELS = HERE.parent / "models"
WRAPPERS = {
    "LidarSensor": "lidar_esc_sensor.py",
    "EIClassifier": "lidar_esc_ei.py",
    "ModelGuidedESC": "lidar_esc_esc.py",
    "SpeedController": "lidar_esc_pid.py",
    "Carrier": "lidar_esc_carrier.py",
}
_MODELS_IMPORT = re.compile(r"\b(from|import) (?:models|lidar_esc_models)(\.|\b)")
_FMI_IMPORT = re.compile(r"\blidar_esc_fmi\b")


def source_hash() -> str:
    """Eight hex digits over the model, wrapper and plumbing sources."""
    h = hashlib.sha256()
    for path in sorted([*MODELS.rglob("*.py"), *MODELS.rglob("*.json"), *HERE.glob("*.py")]):
        h.update(path.read_bytes())
    return h.hexdigest()[:8]


def _rewrite(text: str, package: str, fmi: str) -> str:
    text = _MODELS_IMPORT.sub(lambda m: f"{m.group(1)} {package}{m.group(2)}", text)
    return _FMI_IMPORT.sub(fmi, text)


def _stage(tmp: Path, script: str, tag: str, fmi_version: int = 2) -> tuple[Path, Path, Path]:
    """Copy one FMU's sources under unique names; returns (script, package, plumbing)."""
    stem = Path(script).stem
    package, fmi = f"{stem}_{tag}_models", f"lidar_esc_fmi_{tag}"
    target = tmp / package
    shutil.copytree(MODELS, target, ignore=shutil.ignore_patterns("__pycache__"))
    for py in target.rglob("*.py"):
        py.write_text(_rewrite(py.read_text(), package, fmi))
    wrapper = tmp / f"{stem}_{tag}.py"
    text = _rewrite((HERE / script).read_text(), package, fmi)
    if fmi_version == 3:
        # pythonfmu3's builder finds the slave class by a base named Fmi3Slave in its source.
        text = re.sub(r"^class (\w+)\(LidarEscSlave\):", r"class \1(LidarEscSlave, Fmi3Slave):",
                      text, flags=re.M)
        text = text.replace("\nclass ", "\nfrom pythonfmu3 import Fmi3Slave\n\n\nclass ", 1)
    wrapper.write_text(text)
    plumbing = tmp / f"{fmi}.py"
    text = (HERE / "lidar_esc_fmi.py").read_text()
    if fmi_version == 3:
        text = re.sub(r"^FMI_VERSION = 2$", "FMI_VERSION = 3", text, count=1, flags=re.M)
    plumbing.write_text(text)
    return wrapper, target, plumbing


def _up_to_date(fmu: Path, script: str, tag: str) -> bool:
    """True if ``fmu`` was built from the current sources (its slave module carries the tag)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read("resources/slavemodule.txt").decode() == f"{Path(script).stem}_{tag}"
    except (OSError, KeyError, zipfile.BadZipFile):
        return False


def _runtime_requirement() -> str:
    text = (HERE / "lidar_esc_fmi.py").read_text()
    return re.search(r'^RUNTIME_REQUIREMENT = "([^"]+)"', text, re.M).group(1)


def build_fmus(dest: str | Path = "build/fmus", force: bool = False,
               fmi_version: int = 2) -> dict[str, Path]:
    """Build every FMU into ``dest`` (skipping those already built from the same sources), as
    FMI 2.0 (pythonfmu) or FMI 3.0 (pythonfmu3) co-simulation FMUs from the same wrappers."""
    if fmi_version == 3:
        from pythonfmu3.builder import FmuBuilder
        state = {"canGetAndSetFMUState": True, "canSerializeFMUState": True}
    else:
        from pythonfmu.builder import FmuBuilder
        state = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    # The version is part of the modules' names: FMI 2 and 3 builds can share an interpreter.
    tag = source_hash() + ("f3" if fmi_version == 3 else "")
    built = {}
    for name, script in WRAPPERS.items():
        if not force and _up_to_date(dest / f"{name}.fmu", script, tag):
            built[name] = dest / f"{name}.fmu"
            continue
        with tempfile.TemporaryDirectory(prefix="lidar_esc_build_") as tmp:
            wrapper, package, plumbing = _stage(Path(tmp), script, tag, fmi_version)
            requirements = Path(tmp) / "requirements.txt"
            requirements.write_text(f"{_runtime_requirement()}\n")
            sys.path.insert(0, tmp)
            try:
                built[name] = FmuBuilder.build_FMU(  # pythonfmu3 wants the folder
                    wrapper, dest=dest / f"{name}.fmu" if fmi_version == 2 else dest,
                    project_files=[package, plumbing, requirements], **state)
            finally:
                sys.path.remove(tmp)
                for mod in [m for m in sys.modules if tag in m]:
                    del sys.modules[mod]
    return built


if __name__ == "__main__":
    for name, path in build_fmus(sys.argv[1] if len(sys.argv) > 1 else "build/fmus").items():
        print(f"{name}: {path}")
