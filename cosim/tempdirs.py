"""The master's temporary folders (extracted FMUs and SSPs), which a killed run cannot leak.

Each folder holds a ``.owner`` file that its process keeps locked (fcntl) while it lives. A
finalizer removes the folder when its owner is done with it; a process killed before that
leaves it behind, and the next master to start removes the folders it can prove are such
leftovers: a real folder of this account whose ``.owner`` file is a regular file starting
with ``OWNER_MARK`` and whose lock it can take (an unlocked owner file means its process is
gone, in any PID namespace sharing the folder). A folder without that file is never removed,
whatever its name or age.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import stat
import tempfile
import weakref
from pathlib import Path

PREFIX = "cosim_"
OWNER = ".owner"
OWNER_MARK = b"lidar-esc temporary folder\n"
_swept = False


class TempDir:
    """A temporary folder owned by this process, removed by ``cleanup`` or a finalizer."""

    def __init__(self, kind: str, parent: str | None = None) -> None:
        _sweep_stale_once(parent)
        self.path = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{kind}_", dir=parent))
        fd = os.open(self.path / OWNER, os.O_CREAT | os.O_EXCL | os.O_RDWR | os.O_NOFOLLOW,
                     0o600)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, OWNER_MARK + f"pid {os.getpid()}\n".encode())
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
        candidates = [p for p in root.iterdir() if p.name.startswith(PREFIX)]
    except OSError:
        return removed
    for folder in candidates:
        if _abandoned(folder):
            shutil.rmtree(folder, ignore_errors=True)  # never follows a link inside
            removed.append(folder)
    return removed


def _abandoned(folder: Path) -> bool:
    """Ours (this account's folder holding our owner file) and its owner is gone."""
    try:
        st = os.lstat(folder)
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
            return False
        fd = os.open(folder / OWNER, os.O_RDWR | os.O_NOFOLLOW)
    except OSError:
        return False  # no owner file: not ours to judge, however old
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode) or \
                os.pread(fd, len(OWNER_MARK), 0) != OWNER_MARK:
            return False
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # its process is alive
    finally:
        os.close(fd)
    return True
