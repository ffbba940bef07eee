"""The master's temporary folders (extracted FMUs and SSPs), which a killed run cannot leak.

Each folder holds a ``.owner`` file that its process keeps locked (fcntl) while it lives. A
finalizer removes the folder when its owner is done with it; a process killed before that
leaves it behind, and the next master to start removes every folder whose lock it can take:
an unlocked owner file means its process is gone, in any PID namespace sharing the folder.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
import time
import weakref
from pathlib import Path

PREFIX = "cosim_"
OWNER = ".owner"
# A folder without an owner file is a few microseconds old (being set up) or pre-dates it.
UNOWNED_GRACE_S = 3600.0
_swept = False


class TempDir:
    """A temporary folder owned by this process, removed by ``cleanup`` or a finalizer."""

    def __init__(self, kind: str, parent: str | None = None) -> None:
        _sweep_stale_once(parent)
        self.path = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{kind}_", dir=parent))
        fd = os.open(self.path / OWNER, os.O_CREAT | os.O_RDWR, 0o600)
        fcntl.flock(fd, fcntl.LOCK_EX)
        self._finalizer = weakref.finalize(self, _remove, self.path, fd)

    def cleanup(self) -> None:
        self._finalizer()


def _remove(path: Path, fd: int) -> None:
    shutil.rmtree(path, ignore_errors=True)
    os.close(fd)  # releases the lock only once the folder is gone


def _sweep_stale_once(parent: str | None) -> None:
    global _swept
    if not _swept:
        _swept = True
        sweep_stale(parent)


def sweep_stale(parent: str | None = None) -> list[Path]:
    """Remove the folders that killed masters left behind; returns what was removed."""
    removed = []
    root = Path(parent or tempfile.gettempdir())
    try:
        candidates = [p for p in root.iterdir() if p.name.startswith(PREFIX) and p.is_dir()]
    except OSError:
        return removed
    for folder in candidates:
        if _abandoned(folder):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _abandoned(folder: Path) -> bool:
    owner = folder / OWNER
    try:
        fd = os.open(owner, os.O_RDWR)
    except FileNotFoundError:
        try:
            return time.time() - folder.stat().st_mtime > UNOWNED_GRACE_S
        except OSError:
            return False
    except OSError:
        return False  # not ours to judge (another user's folder)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # its process is alive
    finally:
        os.close(fd)
    return True
