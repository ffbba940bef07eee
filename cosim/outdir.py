"""A run's output folder: one writer at a time, no mixing with an earlier run, atomic files.

The lock is an exclusive ``fcntl.flock`` on the folder itself (its directory descriptor), held
for the run's whole life. Nothing in the folder can be removed to defeat it, and the kernel drops
it when the process ends, however it ends, so a killed run leaves no stale lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from cosim.errors import ConfigError

# What a run writes; an earlier run's copies would mix with the new ones.
RUN_FILES = ("run.json", "results.csv", "summary.json", "checkpoint.json", "checkpoint.tmp",
             "plot.png", "fmu.log", ".run.json.tmp", ".summary.json.tmp", "session.yaml",
             ".session.yaml.tmp")


def check_path(out: Path, flag: str = "--out") -> None:
    """``out`` can be a folder: neither it nor a parent is a file."""
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"{flag} {out}: {parent} is a file, not a folder; choose another "
                              f"{flag}")


def earlier_run(out: Path, overwrite: bool, flag: str = "--out") -> list[str]:
    """The earlier run's files in ``out``; refused unless ``overwrite``."""
    found = [f for f in RUN_FILES if (out / f).exists()] if out.is_dir() else []
    if found and not overwrite:
        raise ConfigError(f"{flag} {out}: holds an earlier run ({', '.join(found)}); add "
                          f"--overwrite to replace it, or choose another {flag}")
    return found


def _busy_message(out: Path, flag: str) -> str:
    fix = " or choose another --out" if flag == "--out" else ""
    where = f"{flag} {out}" if flag == "--out" else str(out)
    return f"{where}: another run is writing there (it holds the folder's lock); wait for it{fix}"


def busy(out: Path) -> bool:
    """Whether another process holds the folder's lock now."""
    try:
        fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def check_fresh(out: Path, overwrite: bool) -> None:
    """Before loading anything: refuse a folder another run is writing, or one holding an
    earlier run unless overwriting."""
    check_path(out)
    if busy(out):
        raise ConfigError(_busy_message(out, "--out"))
    earlier_run(out, overwrite)


class OutDir:
    """The locked folder of one run (``with OutDir(path).claim(...)``)."""

    def __init__(self, path: str | Path, flag: str = "--out") -> None:
        self.path, self.flag = Path(path), flag
        self._fd: int | None = None

    def lock(self) -> OutDir:
        """Create the folder and take its lock, or refuse: another process is writing."""
        check_path(self.path, self.flag)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            fix = f"; choose another {self.flag}" if self.flag == "--out" else ""
            raise ConfigError(f"{self.path}: cannot create or open it ({exc.strerror}){fix}"
                              ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ConfigError(_busy_message(self.path, self.flag)) from None
        self._fd = fd
        return self

    def claim(self, overwrite: bool) -> OutDir:
        """Lock, then (under the lock) refuse or remove an earlier run's files."""
        self.lock()
        try:
            for name in earlier_run(self.path, overwrite, self.flag):
                (self.path / name).unlink()
        except BaseException:
            self.release()
            raise
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> OutDir:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


RESERVED = 64 * 1024  # bytes kept for summary.json: a full disk can still say the run failed


def reserve(path: Path, text: str, size: int = RESERVED) -> None:
    """Write the JSON ``text`` padded with blanks to ``size`` bytes, so that ``write_atomic``
    can fall back to overwriting these blocks when the disk has filled up meanwhile."""
    write_atomic(path, text.ljust(size))


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` so that ``path`` holds the old or the new content, never a part. If the
    disk is full and ``path`` was reserved large enough, its blocks are overwritten in place
    (JSON padded with blanks), which needs no new space."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with tmp.open("w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink()
        data = text.encode()
        size = path.stat().st_size if path.is_file() else 0
        if size < len(data):
            raise
        with path.open("r+b") as fh:
            fh.write(data.ljust(size))  # the same length: no new block is needed
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
