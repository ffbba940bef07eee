"""A sweep's output folder: what makes it the sweep's, and what ``--overwrite`` removes.

Its marker is ``sweep.json``, which lists the files the sweep wrote (``summary.csv``,
``report.md``, the figures); its runs are run folders under ``runs/``, each with its own
``run.json``. A folder holding anything without that marker is not a sweep's and is refused;
``--overwrite`` removes the listed files and the runs' own files, never anything else, and
never a run folder another process holds.
"""

from __future__ import annotations

import json

from cosim import outdir, safefs
from cosim.errors import ConfigError
from cosim.sweep.spec import MAX_RUNS

MARKER = "sweep.json"
FILES = ("sweep.json", "summary.csv", "report.md")
RUNS = "runs"
RUN_ID_BYTES = 128  # a run id is a slug of at most 80 characters, '-' and a hash
# sweep.json lists every run's id: its bound grows with the largest sweep (spec.MAX_RUNS).
MAX_BYTES = outdir.MAX_MARKER_BYTES + MAX_RUNS * RUN_ID_BYTES


def record(sweep) -> dict:
    """What sweep.json says of a sweep (the runs' values are in summary.csv and each run's
    own run.json): its files, axes and run ids, a size that grows by one id a run."""
    return {"sweep": str(sweep.path.resolve()), "base": str(sweep.base), "axes": sweep.axes,
            "runs": [p.run_id for p in sweep.runs]}


def own_files(doc: dict) -> list[str]:
    """The plain file names a sweep.json lists: its fixed files and its figures."""
    files = doc.get("files", list(FILES))
    if not isinstance(files, list):
        return []
    return [n for n in files if isinstance(n, str) and "/" not in n and n not in ("", ".", "..")
            and (n in FILES or n.endswith(".png"))]


def claim(folder: safefs.Folder, overwrite: bool, flag: str = outdir.OUT) -> dict | None:
    """Refuse a folder that is not a sweep's (empty or new is fine); with ``overwrite``
    remove an earlier sweep's files first. Returns the earlier sweep.json, if kept."""
    folder.refuse_links(depth=2)  # the folder, runs/ and every run folder
    doc = outdir.marked(folder, MARKER, "sweep", flag, MAX_BYTES)
    if doc is None:
        return None
    if overwrite:
        remove(folder, doc)
        return None
    return doc


def remove(folder: safefs.Folder, doc: dict) -> None:
    """Remove the sweep's own files and runs; everything is checked before anything goes."""
    runs = []
    if folder.is_dir(RUNS):
        with folder.sub(RUNS) as parent:
            for name in parent.names():
                if not parent.is_dir(name):
                    raise ConfigError(f"{parent.path / name}: not a run folder; move it, then "
                                      "try again")
                with parent.sub(name) as run:
                    if not run.try_lock():
                        raise ConfigError(f"{run.path}: another run is writing there; wait "
                                          "for it")
                    outdir.survey(run)  # refuses what no run.json lists
                runs.append(name)
    files = [n for n in own_files(doc) if folder.is_file(n)]
    if runs:
        with folder.sub(RUNS) as parent:
            for name in runs:
                with parent.sub(name) as run:
                    if not run.try_lock():
                        raise ConfigError(f"{run.path}: another run is writing there; wait "
                                          "for it")
                    outdir.remove_run(run)
                parent.rmdir(name)
        folder.rmdir(RUNS)
    for name in files:
        folder.remove(name)


def mark(folder: safefs.Folder, doc: dict, files: list[str]) -> None:
    """sweep.json: the sweep's runs and the files it wrote (its own)."""
    folder.write_atomic(MARKER, json.dumps({**doc, "files": sorted(set(files) | {MARKER})},
                                           indent=1, default=str) + "\n")


def read_summary(runs: safefs.Folder, run_id: str) -> dict | None:
    """A run's summary, or None if it has none that this version wrote (missing, damaged)."""
    try:
        with runs.sub(run_id) as run:
            doc = json.loads(run.read_bytes("summary.json", outdir.MAX_MARKER_BYTES))
    except (OSError, ValueError, RecursionError, ConfigError):
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics", {}), dict):
        return None
    return doc
