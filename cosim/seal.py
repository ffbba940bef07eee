"""This account's secret for sealing checkpoints: 32 random bytes in a file only it can read.

``$XDG_STATE_HOME/lidar-esc/checkpoint.key`` (by default ``~/.local/state/lidar-esc/``),
created on first use with mode 0600 inside a 0700 folder. A checkpoint's HMAC with this key
means this account wrote it: someone who can write a run's folder but not read this file
cannot forge one, so ``resume`` never runs what another person chose.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from pathlib import Path

from cosim.errors import ConfigError

SIZE = 32


def key_path() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "lidar-esc" / "checkpoint.key"


def key() -> bytes:
    """The key, created if absent; a ConfigError naming the file if it cannot be trusted."""
    path = key_path()
    try:
        return _read(path)
    except FileNotFoundError:
        pass
    try:
        _create(path)
        return _read(path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot create the checkpoint key ({exc.strerror}); set "
                          "XDG_STATE_HOME to a folder of yours") from None


def _read(path: Path) -> bytes:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # a link
            raise ConfigError(f"{path}: the checkpoint key is a symbolic link; remove it") \
                from None
        raise
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
            raise ConfigError(f"{path}: the checkpoint key must be a file of yours that only "
                              "you can read (mode 0600); fix it or remove it")
        data = fh.read(SIZE + 1)
    if len(data) != SIZE:
        raise ConfigError(f"{path}: the checkpoint key is damaged ({len(data)} bytes, not "
                          f"{SIZE}); remove it (checkpoints sealed with it cannot be resumed)")
    return data


def _create(path: Path) -> None:
    """Write the key to a fresh file, then link it into place: two processes creating it at
    once end up with one key, never a half-written one."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(secrets.token_bytes(SIZE))
            fh.flush()
            os.fsync(fh.fileno())
        with contextlib.suppress(FileExistsError):  # another process made it first: use theirs
            os.link(tmp, path)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
