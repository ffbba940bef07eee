"""SHA-256 digests of files: what a run's seal records of the files it depends on, and what
identifies a component's code (an FMU file, a Python class's source files)."""

from __future__ import annotations

import hashlib
from pathlib import Path


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sources_digest(paths: list[Path]) -> str:
    """One digest of source files, by their names and contents (a python: component's)."""
    h = hashlib.sha256()
    for path in paths:
        h.update(path.name.encode() + b"\0" + sha256_file(path).encode())
    return h.hexdigest()
