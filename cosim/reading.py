"""Files the master reads (scenario, system, sweep, contracts and input files, archives): only
regular files, and never more than a bound.

A FIFO blocks an ``open`` until someone writes to it, and a device (``/dev/zero``) reports a
size of 0 and never ends, so neither a size check nor ``Path.is_file`` before the open makes
a read safe (the name may be replaced in between). The file is opened without blocking and
checked on its descriptor; what is read is then counted while it is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cosim.errors import ConfigError


def open_regular(path: str | Path, what: str = "file"):
    """``path`` opened for reading in binary, if it is a regular file (through a link the
    user made, too); a ConfigError naming it otherwise, and FileNotFoundError if it is
    missing."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode)
                    or stat.S_ISBLK(mode) else "a folder" if stat.S_ISDIR(mode) else
                    "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            raise ConfigError(f"{path}: {kind}, not a regular file ({_a(what)} must be one)")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (counted while reading: a file
    that grows meanwhile is still refused)."""
    with open_regular(path, what) as fh:
        hint = os.fstat(fh.fileno()).st_size + 1  # a read of n bytes allocates n first
        chunks, total = [], 0
        while total <= limit:
            size = min(hint if not chunks else 1 << 20, limit + 1 - total)
            chunk = fh.read(size)
            chunks.append(chunk)
            total += len(chunk)
            if len(chunk) < size:  # a regular file reads short only at its end
                break
        data = b"".join(chunks)
    if len(data) > limit:
        raise ConfigError(f"{path}: larger than {_size(limit)}; {_a(what)} is far smaller")
    return data


def _a(what: str) -> str:
    """'an FMU', 'an SSP', 'an input file', 'a scenario ...': the article English wants."""
    return f"{'an' if what[:1] in 'aeiouFS' else 'a'} {what}"


def _size(n: int) -> str:
    return f"{n >> 20} MB" if n >= 1 << 20 else f"{n} bytes"


class BoundedLines:
    """The lines of a binary file, each decoded as UTF-8, with the bytes counted: more than
    ``limit`` in all, or a line longer than ``max_line``, is a ConfigError naming ``path``."""

    def __init__(self, fh, path, limit: int, max_line: int, what: str = "file") -> None:
        self.fh, self.path, self.limit, self.max_line, self.what = fh, path, limit, max_line, what
        self.read = 0
        self.line = 0

    def __iter__(self):
        return self

    def __next__(self) -> str:
        data = self.fh.readline(self.max_line + 1)
        if not data:
            raise StopIteration
        self.line += 1
        self.read += len(data)
        if self.read > self.limit:
            raise ConfigError(f"{self.path}: larger than {_size(self.limit)}; "
                              f"{_a(self.what)} is far smaller")
        if len(data) > self.max_line:
            raise ConfigError(f"{self.path}: line {self.line} is longer than "
                              f"{_size(self.max_line)}; not {_a(self.what)}")
        return data.decode("utf-8")
