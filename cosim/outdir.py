"""A run's output folder: one writer at a time, no mixing with an earlier run, and nothing
touched that the program did not write.

The lock is an exclusive ``fcntl.flock`` on the folder itself (its directory descriptor), held
for the run's whole life. Nothing in the folder can be removed to defeat it, and the kernel drops
it when the process ends, however it ends, so a killed run leaves no stale lock.

A run's marker is ``run.json``, which lists the files the run creates: the two every run
writes first (results.csv, summary.json) from the start, each other one (fmu.log, a
checkpoint, a plot, session.yaml) just before the run creates it (``created``), so that a run
killed at any moment leaves no file of its own unlisted, and a file of a run's name that the
run never made (a user's, put there later) is never among them. Every file is written
through the folder's descriptor (``cosim.safefs``).
``--overwrite`` removes only the files an earlier ``run.json`` lists (and their temporary
files); a file of one of the run's names (``RUN_FILES``) that no ``run.json`` lists, or a
link, is refused by name. A ``run.json`` written before runs listed what they created
(``FORMAT`` absent) listed every name; of those only the files its run certainly wrote count
as its own (``_legacy_own``), and the others are refused by name, never removed.
"""

from __future__ import annotations

import json
from pathlib import Path

from cosim import safefs
from cosim.errors import ConfigError

MARKER = "run.json"
# What a run writes; an earlier run's copies would mix with the new ones.
RUN_FILES = ("run.json", "results.csv", "summary.json", "checkpoint.json", "plot.png", "fmu.log",
             "vars.png", "session.yaml")  # vars.png: ``lidar-esc plot --vars``, later
_LEGACY_TEMPORARIES = ("checkpoint.tmp", ".run.json.tmp", ".summary.json.tmp")  # before format 2
MAX_MARKER_BYTES = 1 << 20
# How messages name the output folder by default: the library's argument, out=PATH (the
# command line says --out PATH, lidar_esc.cli.cli_words).
OUT = "out"
FORMAT = 2  # run.json's "files" lists what the run created (1, unmarked: every name)


def _named(flag: str, path) -> str:
    return f"{flag}={path}" if flag == OUT else f"{flag} {path}"


def check_path(out: Path, flag: str = OUT) -> None:
    """``out`` can be a folder: neither it nor a parent is a file."""
    for parent in (out, *out.parents):
        if (parent.exists() or parent.is_symlink()) and not parent.is_dir():
            raise ConfigError(f"{_named(flag, out)}: {parent} is a file, not a folder; "
                              f"choose another {flag}")


def _busy_message(out: Path, flag: str) -> str:
    fix = f" or choose another {OUT}" if flag == OUT else ""
    where = _named(flag, out) if flag == OUT else str(out)
    return f"{where}: another run is writing there (it holds the folder's lock); wait for it{fix}"


def busy(out: Path) -> bool:
    """Whether another process holds the folder's lock now."""
    try:
        folder = safefs.Folder.open(out)
    except OSError:
        return False
    with folder:
        return not folder.try_lock()


def refuse_if_held_above(out: Path, flag: str = OUT, stop: Path | None = None) -> None:
    """A folder inside one that another process holds (a running sweep's or reproduction's)
    is theirs to write."""
    held = safefs.held_above(out, stop)
    if held is not None:
        raise ConfigError(f"{_named(flag, out)}: inside {held}, which another process is "
                          f"writing (a sweep or a reproduction holds its lock); wait for it, or "
                          f"choose another {flag}")


def read_marker(folder: safefs.Folder, name: str, what: str,
                limit: int = MAX_MARKER_BYTES) -> dict:
    """A marker JSON object (run.json, sweep.json, ...) of at most ``limit`` bytes, or a
    ConfigError naming it."""
    path = folder.path / name
    try:
        doc = json.loads(folder.read_bytes(name, limit))
    except (OSError, ValueError, RecursionError):
        doc = None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: not {what} this program wrote; the folder is not one of "
                          "its outputs; choose another folder")
    return doc


def marked(folder: safefs.Folder, marker: str, who: str, flag: str = OUT,
           limit: int = MAX_MARKER_BYTES) -> dict | None:
    """The marker of ``who`` (a sweep, an export, ...) in the folder, or None if the folder is
    empty; a folder holding anything without that marker is not ``who``'s and is refused."""
    names = folder.names()
    if not names:
        return None
    if marker not in names:
        shown = ", ".join(names[:4]) + (" ..." if len(names) > 4 else "")
        raise ConfigError(f"{_named(flag, folder.path)}: holds {shown}, which no {who} of this "
                          f"program wrote (no {marker}); choose a new or empty folder")
    return read_marker(folder, marker, f"a {who}'s {marker}", limit)


def listed(doc: dict, allowed) -> list[str]:
    """The plain file names a marker lists as its own, among ``allowed``."""
    files = doc.get("files", list(allowed))
    return [n for n in files if isinstance(n, str) and n in allowed] if isinstance(
        files, list) else []


def survey(folder: safefs.Folder) -> tuple[list[str], list[str]]:
    """(the earlier run's own files, files of the run's names that no run.json lists)."""
    folder.refuse_links()
    names = folder.names()
    ours: list[str] = []
    if MARKER in names:
        own = run_files(read_marker(folder, MARKER, "a run's run.json"))
        ours = [n for n in names if n in own or any(safefs.is_temporary(n, f) for f in own)]
    else:  # a run stopped while writing its run.json leaves only that file's temporary
        ours = [n for n in names if safefs.is_temporary(n, MARKER)]
    reserved = [n for n in names if n in RUN_FILES or any(safefs.is_temporary(n, f)
                                                          for f in RUN_FILES)]
    return ours, [n for n in reserved if n not in ours]


def _check(folder: safefs.Folder, path: Path, overwrite: bool, flag: str) -> list[str]:
    ours, foreign = survey(folder)
    where, fix = (_named(flag, path), f", or choose another {flag}") if flag else (str(path), "")
    if foreign:
        raise ConfigError(f"{where}: holds {', '.join(foreign)}, which no run of this program "
                          f"wrote (no run.json lists them); move them{fix}")
    if ours and not overwrite:
        raise ConfigError(f"{where}: holds an earlier run ({', '.join(ours)}); pass "
                          f"overwrite=True to replace it{fix}")
    return ours


def check_fresh(out: Path, overwrite: bool) -> None:
    """Before loading anything: refuse a folder another run is writing, one inside a folder
    another process holds, or one holding an earlier run unless overwriting."""
    check_path(out)
    refuse_if_held_above(out)
    try:
        folder = safefs.Folder.open(out)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise _unopenable(out, exc, OUT) from None
    with folder:
        if not folder.try_lock():
            raise ConfigError(_busy_message(out, OUT))
        _check(folder, out, overwrite, OUT)


def _unopenable(path: Path, exc: OSError, flag: str) -> ConfigError:
    if path.is_symlink():
        return safefs.planted(path, "a symbolic link")
    fix = f"; choose another {flag}" if flag == OUT else ""
    return ConfigError(f"{path}: cannot create or open it ({exc.strerror}){fix}")


class OutDir:
    """The locked folder of one run (``with OutDir(path).claim(...)``); ``folder`` writes in it.

    ``root``: a folder above ``path`` (a sweep's --out) from which every component of the path
    is opened without following a link, and whose holder (the sweep) this run belongs to."""

    def __init__(self, path: str | Path, flag: str = OUT, root: str | Path | None = None,
                 ) -> None:
        self.path, self.flag = Path(path), flag
        self.root = Path(root) if root is not None else None
        self.folder: safefs.Folder | None = None

    def _open(self) -> safefs.Folder:
        if self.root is None:
            return safefs.Folder.open(self.path, create=True)
        with safefs.Folder.open(self.root, create=True) as root:
            return safefs.open_under(root, self.path.relative_to(self.root).parts, create=True)

    def lock(self) -> OutDir:
        """Create the folder and take its lock, or refuse: another process is writing."""
        check_path(self.path, self.flag)
        refuse_if_held_above(self.path, self.flag, self.root)
        try:
            folder = self._open()
        except OSError as exc:
            raise _unopenable(self.path, exc, self.flag) from None
        if not folder.try_lock():
            folder.close()
            raise ConfigError(_busy_message(self.path, self.flag))
        self.folder = folder
        return self

    def claim(self, overwrite: bool) -> OutDir:
        """Lock, then (under the lock) refuse or remove an earlier run's files."""
        self.lock()
        try:
            for name in _check(self.folder, self.path, overwrite, self.flag):
                self.folder.remove(name)
        except BaseException:
            self.release()
            raise
        return self

    def release(self) -> None:
        if self.folder is not None:
            self.folder.close()  # closing the descriptor drops the flock
            self.folder = None

    def __enter__(self) -> OutDir:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


RESERVED = 64 * 1024  # bytes kept for summary.json: a full disk can still say the run failed


def reserve(folder: safefs.Folder, name: str, text: str, size: int = RESERVED) -> None:
    """Write the JSON ``text`` padded with blanks to ``size`` bytes, so that a later
    ``write_atomic`` can fall back to overwriting these blocks when the disk has filled up."""
    folder.write_atomic(name, text.ljust(size))


def run_files(doc: dict) -> set[str]:
    """The files of the run whose run.json is ``doc``: those it lists as created."""
    if doc.get("format") != FORMAT:
        return _legacy_own(doc)
    return set(listed(doc, RUN_FILES)) | {MARKER}


def _legacy_own(doc: dict) -> set[str]:
    """An older run.json listed every name a run might write (or, older still, none); its run
    certainly wrote only these: its results, its summary, and its checkpoint and plot if it
    was asked for them (fmu.log: any run with a message)."""
    own = {MARKER, "results.csv", "summary.json", "fmu.log"}
    if doc.get("checkpoint_every"):
        own.add("checkpoint.json")
    if doc.get("plot", True):
        own.add("plot.png")
    if "files" not in doc:  # written before runs listed their files
        own |= set(_LEGACY_TEMPORARIES)
    return own


FIRST = ("results.csv", "summary.json")  # what a run creates as it starts, every time


def mark_run(folder: safefs.Folder, invocation: dict) -> None:
    """run.json: how to run it again, and the files the run creates as it starts; the list
    grows as it creates others (``created``)."""
    doc = {**invocation, "format": FORMAT, "files": [MARKER, *FIRST]}
    folder.write_atomic(MARKER, json.dumps(doc, indent=2) + "\n")


def created(folder: safefs.Folder, *names: str) -> None:
    """The run in ``folder`` creates these files now: run.json lists them (before they exist,
    so a kill in between leaves none unlisted), and ``--overwrite`` and ``plot`` may replace
    them later."""
    doc = read_marker(folder, MARKER, "a run's run.json")
    files = doc.get("files") if isinstance(doc.get("files"), list) else []
    if doc.get("format") != FORMAT:  # a resumed older run: it keeps what it certainly wrote
        files = sorted(_legacy_own(doc) & set(RUN_FILES))
    new = [n for n in names if n not in files and n in RUN_FILES]
    if new or doc.get("format") != FORMAT:
        folder.write_atomic(MARKER, json.dumps({**doc, "format": FORMAT,
                                                "files": [*files, *new]}, indent=2) + "\n")


def is_run_folder(folder: safefs.Folder) -> bool:
    return folder.is_file(MARKER)


def remove_run(folder: safefs.Folder) -> None:
    """Remove the files of the run in ``folder`` (its run.json lists them); a file that no
    run.json lists, or a link, is refused by name."""
    for name in _check(folder, folder.path, True, ""):
        folder.remove(name)
