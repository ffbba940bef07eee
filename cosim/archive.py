"""FMU and SSP archives checked before anything is read from or extracted out of them.

A zip archive is refused if a member could land outside the extraction folder (absolute,
drive-letter, backslash or ``..`` names), is a symbolic link, or if the archive would expand
beyond ``MAX_UNPACKED_BYTES`` or by more than ``MAX_RATIO`` (a zip bomb). XML read from an
archive may not declare entities, so no parser can expand or fetch one.
"""

from __future__ import annotations

import stat
import zipfile
from pathlib import Path, PurePosixPath

from cosim.errors import ConfigError, exhausted

MAX_MEMBERS = 20_000
MAX_UNPACKED_BYTES = 1 << 30  # 1 GiB; our FMUs unpack to 0.8 MB
# Stored members have ratio 1 and deflated code or tables 2 to 10; a zip bomb 100s to 1000s.
MAX_RATIO = 100
RATIO_FLOOR_BYTES = 16 << 20  # archives that unpack to less than this are never a bomb
MAX_XML_BYTES = 64 << 20


def _unsafe_name(name: str) -> str | None:
    if "\\" in name:
        return "a backslash in the name"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "an absolute path"
    if ".." in PurePosixPath(name).parts:
        return "a '..' component"
    return None


def check_zip(path: Path, where: str, kind: str) -> list[zipfile.ZipInfo]:
    """The archive's members, after the checks of the module docstring (a ConfigError).
    Only a regular file is opened as an archive (``cosim.reading``): a FIFO or a device is
    refused before a byte of it is read."""
    from cosim.reading import open_regular

    try:
        with open_regular(path, kind) as fh:
            if not zipfile.is_zipfile(fh):
                raise ConfigError(f"{where}: {path} is not an {kind} (not a zip archive)")
            with zipfile.ZipFile(fh) as z:
                members = z.infolist()
    except ConfigError as exc:
        text = str(exc)
        raise ConfigError(text if text.startswith(where) else f"{where}: {text}") from None
    except (OSError, zipfile.BadZipFile) as exc:
        if exhausted(exc) is not None:
            raise  # a limit of this process (too many open files), not the archive's
        raise ConfigError(f"{where}: cannot read {path} ({getattr(exc, 'strerror', None) or exc})"
                          ) from None
    if len(members) > MAX_MEMBERS:
        raise ConfigError(f"{where}: {path} holds {len(members)} files (limit {MAX_MEMBERS}); "
                          "refusing it")
    for m in members:
        why = _unsafe_name(m.filename)
        if why:
            raise ConfigError(f"{where}: {path} holds {m.filename!r}, {why}; refusing it")
        if stat.S_ISLNK(m.external_attr >> 16):
            raise ConfigError(f"{where}: {path} holds a symbolic link {m.filename!r}; "
                              "refusing it")
        if m.file_size > RATIO_FLOOR_BYTES and m.file_size / max(1, m.compress_size) > MAX_RATIO:
            raise ConfigError(f"{where}: {path} member {m.filename!r} would unpack "
                              f"{m.file_size / max(1, m.compress_size):.0f} times its size "
                              f"(limit {MAX_RATIO}), like a zip bomb; refusing it")
    unpacked = sum(m.file_size for m in members)
    packed = max(1, sum(m.compress_size for m in members))
    if unpacked > MAX_UNPACKED_BYTES:
        raise ConfigError(f"{where}: {path} would unpack to {unpacked / 2**20:.0f} MB (limit "
                          f"{MAX_UNPACKED_BYTES >> 20} MB); refusing it")
    if unpacked > RATIO_FLOOR_BYTES and unpacked / packed > MAX_RATIO:
        raise ConfigError(f"{where}: {path} would unpack {unpacked / packed:.0f} times its size "
                          f"(limit {MAX_RATIO}), like a zip bomb; refusing it")
    return members


def read_member(path: Path, name: str, where: str, limit: int = MAX_XML_BYTES) -> bytes | None:
    """One member's bytes (None if absent), at most ``limit`` of them."""
    with zipfile.ZipFile(path) as z:
        try:
            info = z.getinfo(name)
        except KeyError:
            return None
        if info.file_size > limit:
            raise ConfigError(f"{where}: {path}: {name} is {info.file_size >> 20} MB (limit "
                              f"{limit >> 20} MB); refusing it")
        return z.read(info)


def check_xml(data: bytes, where: str) -> None:
    """Refuse XML that declares entities (billion laughs, external entities: XXE)."""
    from defusedxml import ElementTree as SafeET

    try:
        SafeET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except (SafeET.EntitiesForbidden, SafeET.ExternalReferenceForbidden,
            SafeET.DTDForbidden) as exc:
        raise ConfigError(f"{where}: declares XML entities ({type(exc).__name__}); "
                          "refusing it") from None
    except SafeET.ParseError as exc:
        raise ConfigError(f"{where}: not well-formed XML ({exc})") from None


def extract(path: Path, dest: Path, where: str, kind: str = "FMU",
            inside: Path | None = None) -> Path:
    """Extract a checked archive into ``dest`` (created; it must lie inside ``inside`` if
    given), member by member, each checked to land inside ``dest``."""
    members = check_zip(path, where, kind)
    if inside is not None and not dest.resolve().is_relative_to(inside.resolve()):
        raise ConfigError(f"{where}: {dest} lies outside {inside}; refusing to extract there")
    dest.mkdir(parents=True, exist_ok=True)
    root = dest.resolve()
    with zipfile.ZipFile(path) as z:
        for m in members:
            if not (root / m.filename).resolve().is_relative_to(root):
                raise ConfigError(f"{where}: {path} member {m.filename!r} would land outside "
                                  "its folder; refusing it")
            try:
                z.extract(m, dest)
            except OSError as exc:  # a full disk: name the file that could not be written
                if exc.filename:
                    raise
                raise OSError(exc.errno, exc.strerror, str(dest / m.filename)) from None
    return dest
