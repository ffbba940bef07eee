"""Files in an output folder, opened relative to the folder's descriptor and never through a link.

A ``Folder`` is an open directory descriptor. Every file in it is opened with ``dir_fd`` and
``O_NOFOLLOW``, a new file with ``O_EXCL`` too, and a temporary file gets a fresh random name,
so a symbolic link planted in the folder (or the folder renamed under the program) can neither
redirect a write nor be reused. ``links`` finds planted links before anything is written, so
they are refused by name; ``O_NOFOLLOW`` catches one planted later (ELOOP). Subfolders are
opened the same way, component by component.

Only the folder the user names is opened by path (its parents may be links the user made;
its last component may not).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import os
import secrets
import stat
from pathlib import Path

from cosim.errors import ConfigError

_DIR = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC
_NEW = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
_MODES = {"r": os.O_RDONLY, "rb": os.O_RDONLY, "r+b": os.O_RDWR, "a": os.O_WRONLY | os.O_APPEND,
          "ab": os.O_WRONLY | os.O_APPEND}
TEMPORARY = ".tmp"  # every temporary file is ``.<name>.<16 hex digits>.tmp``


def is_temporary(name: str, of: str | None = None) -> bool:
    """Whether ``name`` is one of this module's temporary files (of the file ``of``)."""
    if not (name.startswith(".") and name.endswith(TEMPORARY)):
        return False
    stem, _, token = name[1: -len(TEMPORARY)].rpartition(".")
    return (len(token) == 16 and all(c in "0123456789abcdef" for c in token)
            and (of is None or stem == of))


def planted(path: Path, what: str = "a symbolic link") -> ConfigError:
    return ConfigError(f"{path}: {what} in an output folder; the program never writes through "
                       "a link it did not make; remove it, or choose another folder")


class Folder:
    """An open directory; ``path`` is only for messages and for tools that need a path."""

    def __init__(self, fd: int, path: Path) -> None:
        self.fd, self.path = fd, Path(path)

    @classmethod
    def open(cls, path: str | Path, create: bool = False) -> Folder:
        """The folder at ``path`` (created with its parents if ``create``); its own name must
        not be a link. Raises OSError (ELOOP for a link, ENOTDIR for a file)."""
        path = Path(path)
        if create:
            path.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(FileExistsError):
                os.mkdir(path)
        return cls(os.open(path, _DIR), path)

    def sub(self, name: str, create: bool = False) -> Folder:
        """A subfolder (one name, no '/'), opened without following a link."""
        _plain(name)
        if create:
            with contextlib.suppress(FileExistsError):
                os.mkdir(name, dir_fd=self.fd)
        return Folder(os.open(name, _DIR, dir_fd=self.fd), self.path / name)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> Folder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- locks ------------------------------------------------------------------------------
    def try_lock(self) -> bool:
        """An exclusive flock on the folder itself; False if another process holds it."""
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            return False

    # --- what is in it ----------------------------------------------------------------------
    def names(self) -> list[str]:
        return sorted(os.listdir(self.fd))

    def lstat(self, name: str) -> os.stat_result | None:
        try:
            return os.stat(_plain(name), dir_fd=self.fd, follow_symlinks=False)
        except FileNotFoundError:
            return None

    def is_file(self, name: str) -> bool:
        st = self.lstat(name)
        return st is not None and stat.S_ISREG(st.st_mode)

    def is_dir(self, name: str) -> bool:
        st = self.lstat(name)
        return st is not None and stat.S_ISDIR(st.st_mode)

    def links(self, depth: int = 0) -> list[Path]:
        """Symbolic links (and other non-files, such as FIFOs) in the folder, and in its
        subfolders down to ``depth`` levels."""
        found = []
        for name in self.names():
            st = self.lstat(name)
            if st is None:
                continue
            if stat.S_ISDIR(st.st_mode):
                if depth > 0:
                    with self.sub(name) as child:
                        found += child.links(depth - 1)
            elif not stat.S_ISREG(st.st_mode):
                found.append(self.path / name)
        return found

    def refuse_links(self, depth: int = 0) -> None:
        """One line naming the first planted link (a ConfigError)."""
        found = self.links(depth)
        if found:
            what = "a symbolic link" if found[0].is_symlink() else "not a regular file"
            raise planted(found[0], what)

    # --- files ------------------------------------------------------------------------------
    def create(self, name: str, binary: bool = False, mode: int = 0o644):
        """A new file (``O_EXCL``: refused if anything of that name exists, a link too)."""
        fd = os.open(_plain(name), _NEW, mode, dir_fd=self.fd)
        return _wrap(fd, "wb" if binary else "w")

    def open_file(self, name: str, mode: str = "r"):
        """An existing regular file of the folder, never through a link."""
        fd = os.open(_plain(name), _MODES[mode] | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=self.fd)
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise OSError(errno.EINVAL, "not a regular file", str(self.path / name))
        return _wrap(fd, mode)

    def read_bytes(self, name: str, limit: int) -> bytes:
        with self.open_file(name, "rb") as fh:
            data = fh.read(limit + 1)
        if len(data) > limit:
            raise ConfigError(f"{self.path / name}: larger than {limit} bytes; it is not a file "
                              "this program wrote")
        return data

    def truncate(self, name: str, size: int) -> None:
        with self.open_file(name, "r+b") as fh:
            fh.truncate(size)

    def remove(self, name: str) -> None:
        """Remove a file (a link itself, never its target); a missing file is fine."""
        with contextlib.suppress(FileNotFoundError):
            os.unlink(_plain(name), dir_fd=self.fd)

    def rmdir(self, name: str) -> bool:
        """Remove an empty subfolder; False if it is not empty."""
        try:
            os.rmdir(_plain(name), dir_fd=self.fd)
            return True
        except FileNotFoundError:
            return True
        except OSError as exc:
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST):
                return False
            raise

    def temporary(self, name: str, binary: bool = True):
        """(a fresh temporary file for ``name``, its name)."""
        tmp = f".{_plain(name)}.{secrets.token_hex(8)}{TEMPORARY}"
        return self.create(tmp, binary=binary), tmp

    def write_atomic(self, name: str, data: str | bytes, replace: bool = True) -> None:
        """``name`` holds the old content or the new, never a part: a fresh temporary file,
        fsync, then a rename inside the folder (a rename replaces a planted link itself, never
        its target). ``replace=False`` refuses an existing ``name`` (EEXIST).

        On a full disk, a file reserved large enough (``reserve``) is overwritten in place:
        JSON padded with blanks, the same length, so no new block is needed."""
        data = data.encode() if isinstance(data, str) else data
        tmp = None
        try:
            fh, tmp = self.temporary(name)
            with fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            if replace:
                os.replace(tmp, name, src_dir_fd=self.fd, dst_dir_fd=self.fd)
            else:
                os.link(tmp, name, src_dir_fd=self.fd, dst_dir_fd=self.fd,
                        follow_symlinks=False)
                self.remove(tmp)
            tmp = None
        except OSError as exc:
            if tmp is not None:
                self.remove(tmp)
            if not replace or exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
                raise
            self._overwrite_reserved(name, data, exc)
        except BaseException:
            if tmp is not None:
                self.remove(tmp)
            raise

    def _overwrite_reserved(self, name: str, data: bytes, exc: OSError) -> None:
        st = self.lstat(name)
        if st is None or not stat.S_ISREG(st.st_mode) or st.st_size < len(data):
            raise exc
        with self.open_file(name, "r+b") as fh:
            fh.write(data.ljust(st.st_size))
            fh.flush()
            os.fsync(fh.fileno())

    def save_figure(self, name: str, fig, **savefig) -> None:
        """A matplotlib figure, rendered in memory and written atomically."""
        buffer = io.BytesIO()
        fig.savefig(buffer, format=Path(name).suffix.lstrip(".") or "png", **savefig)
        self.write_atomic(name, buffer.getvalue())


def _plain(name: str) -> str:
    if not name or "/" in name or name in (".", "..") or "\0" in name:
        raise ValueError(f"{name!r} is not a plain file name")
    return name


def _wrap(fd: int, mode: str):
    try:
        if "b" in mode:
            return os.fdopen(fd, mode)
        return os.fdopen(fd, mode, encoding="utf-8", newline="")
    except BaseException:
        os.close(fd)
        raise


def open_under(root: Folder, parts: tuple[str, ...] | list[str], create: bool = False) -> Folder:
    """``root/parts[0]/parts[1]/...``, each component opened without following a link."""
    folder = root
    for i, name in enumerate(parts):
        child = folder.sub(name, create=create)
        if i:
            folder.close()
        folder = child
    return folder


def _held() -> set[str]:
    """'dev:inode' of every file another process holds an flock on (from /proc/locks, which
    reading changes nothing; empty where there is none)."""
    try:
        text = Path("/proc/locks").read_text()
    except OSError:
        return set()
    held = set()
    for line in text.splitlines():
        fields = line.split()
        if len(fields) >= 6 and fields[1] == "FLOCK" and fields[4] != str(os.getpid()):
            held.add(fields[5])
    return held


def _ident(st: os.stat_result) -> str:
    return f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"


def held_above(path: Path, stop: Path | None = None) -> Path | None:
    """The nearest existing parent of ``path`` that another process holds locked (a sweep
    writing its runs, a reproduction), below ``stop``; None if there is none."""
    path = Path(os.path.abspath(path))
    stop = Path(os.path.abspath(stop)) if stop is not None else None
    held = _held()
    for parent in path.parents if held else ():
        if stop is not None and (parent == stop or stop.is_relative_to(parent)):
            return None
        with contextlib.suppress(OSError):
            if _ident(os.stat(parent)) in held:
                return parent
    return None
