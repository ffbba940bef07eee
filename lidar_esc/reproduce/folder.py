"""The reproduction's output folder: its manifest, and what ``--overwrite`` removes.

The manifest ``reproduction.json`` lists the experiments' sweep folders and the report's
files, and the fingerprint of what made them (the code and scenario files, the packages'
versions). Into its own folder made by the same fingerprint, ``reproduce`` resumes (runs
already complete are kept); made by another, it needs ``--overwrite``, which removes only the
listed files and the sweeps' own files. Any other non-empty folder is refused.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from cosim import outdir, safefs
from cosim.errors import ConfigError
from cosim.sweep import folder as sweep_folder

MARKER = "reproduction.json"
REPO = Path(__file__).resolve().parents[2]
_SOURCES = ("cosim/**/*.py", "models/**/*.py", "models/data/*.json", "fmus/**/*.py",
            "lidar_esc/**/*.py", "scenarios/**/*.yaml")


def fingerprint() -> dict:
    """What the runs' results depend on: every source and scenario file, and the versions of
    the packages that run them."""
    from cosim.run import versions

    h = hashlib.sha256()
    for pattern in _SOURCES:
        for path in sorted(REPO.glob(pattern)):
            h.update(str(path.relative_to(REPO)).encode() + b"\0" + path.read_bytes() + b"\0")
    return {"code": h.hexdigest(), "versions": versions()}


def claim(folder: safefs.Folder, overwrite: bool, made_by: dict) -> dict:
    """Refuse a folder that is not a reproduction's; with ``overwrite`` empty an earlier one
    (its own files only); a reproduction of another fingerprint needs ``overwrite``. Returns
    the earlier manifest to resume (empty if starting afresh)."""
    folder.refuse_links(depth=3)  # the folder, the sweeps, their runs/ and the run folders
    doc = outdir.marked(folder, MARKER, "reproduction")
    if doc is None:
        return {}
    if overwrite:
        remove(folder, doc)
        return {}
    if doc.get("fingerprint") != made_by:
        raise ConfigError(f"out={folder.path}: holds a reproduction made by other code, "
                          "scenarios or package versions; pass overwrite=True to start afresh, "
                          "or choose another out")
    return doc


def listed_names(doc: dict, key: str) -> list[str]:
    values = doc.get(key, [])
    return [n for n in values if isinstance(n, str) and n and "/" not in n
            and n not in (".", "..")] if isinstance(values, list) else []


def remove(folder: safefs.Folder, doc: dict) -> None:
    """Remove the earlier reproduction's sweeps (their own files) and report files."""
    for name in listed_names(doc, "experiments"):
        if folder.is_dir(name):
            with folder.sub(name) as sweep:
                sweep_folder.claim(sweep, overwrite=True)
            folder.rmdir(name)
    for name in listed_names(doc, "files"):
        if folder.is_file(name):
            folder.remove(name)
    folder.remove(MARKER)


def mark(folder: safefs.Folder, made_by: dict, experiments: list[str], files: list[str],
         complete: bool) -> None:
    folder.write_atomic(MARKER, json.dumps({
        "lidar_esc": "reproduction", "complete": complete, "fingerprint": made_by,
        "experiments": sorted(set(experiments)), "files": sorted(set(files))}, indent=1) + "\n")


def publish(folder: safefs.Folder, staging: Path, earlier: list[str]) -> list[str]:
    """Write the staged report files into the folder: a file of the earlier reproduction is
    replaced, any other name must be new (``O_EXCL``). Returns their names."""
    names = sorted(p.name for p in staging.iterdir() if p.is_file())
    for name in names:
        folder.write_atomic(name, (staging / name).read_bytes(), replace=name in earlier)
    return names
