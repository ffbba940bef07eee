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


def _stage(tmp: Path, script: str, tag: str) -> tuple[Path, Path, Path]:
    """Copy one FMU's sources under unique names; returns (script, package, plumbing)."""
    stem = Path(script).stem
    package, fmi = f"{stem}_{tag}_models", f"lidar_esc_fmi_{tag}"
    target = tmp / package
    shutil.copytree(MODELS, target, ignore=shutil.ignore_patterns("__pycache__"))
    for py in target.rglob("*.py"):
        py.write_text(_rewrite(py.read_text(), package, fmi))
    wrapper = tmp / f"{stem}_{tag}.py"
    wrapper.write_text(_rewrite((HERE / script).read_text(), package, fmi))
    plumbing = tmp / f"{fmi}.py"
    plumbing.write_text((HERE / "lidar_esc_fmi.py").read_text())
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


def build_fmus(dest: str | Path = "build/fmus", force: bool = False) -> dict[str, Path]:
    """Build every FMU into ``dest`` (skipping those already built from the same sources)."""
    from pythonfmu.builder import FmuBuilder

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    tag = source_hash()
    built = {}
    for name, script in WRAPPERS.items():
        if not force and _up_to_date(dest / f"{name}.fmu", script, tag):
            built[name] = dest / f"{name}.fmu"
            continue
        with tempfile.TemporaryDirectory(prefix="lidar_esc_build_") as tmp:
            wrapper, package, plumbing = _stage(Path(tmp), script, tag)
            requirements = Path(tmp) / "requirements.txt"
            requirements.write_text(f"{_runtime_requirement()}\n")
            sys.path.insert(0, tmp)
            try:
                built[name] = FmuBuilder.build_FMU(
                    wrapper, dest=dest / f"{name}.fmu",
                    project_files=[package, plumbing, requirements],
                    canGetAndSetFMUstate=True, canSerializeFMUstate=True)
            finally:
                sys.path.remove(tmp)
                for mod in [m for m in sys.modules if tag in m]:
                    del sys.modules[mod]
    return built


if __name__ == "__main__":
    for name, path in build_fmus(sys.argv[1] if len(sys.argv) > 1 else "build/fmus").items():
        print(f"{name}: {path}")
