"""Where a ``python:`` component's code lives, found without running any of it.

``python: package.module:Class`` names a module on ``sys.path``; ``python: file.py:Class`` a
file relative to the system file. Before anything is imported, the module's file is located
the way the import system would find it, but without importing its parent packages (a
package's ``__init__`` is code too): the top-level name through ``importlib.util.find_spec``
(which runs no module), each further part in its parent's folders (``PathFinder``). The file
is then read as text and parsed (``ast``, which runs nothing) to check that it defines the
class at its top level. A program entry (a ``__main__`` module, which runs a command line
when imported) and a standard-library module are refused by name.

So ``info``, ``check-system``, ``check`` and ``export`` can name a component's file, and
refuse a reference that cannot be a component, without running it; and the digests of a
component's source files (a checkpoint's, a session's) are taken before anything is
imported.
"""

from __future__ import annotations

import ast
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

from cosim.errors import ConfigError, brief

MAX_SOURCE_BYTES = 8 << 20  # a component module is a few kB; no generated monster is parsed


def split(ref, where: str) -> tuple[str, str]:
    """(module or file, class name) of 'module:Class' or 'file.py:Class'."""
    module, _, cls = str(ref).rpartition(":")
    if not module or not cls.isidentifier():
        raise ConfigError(f"{where}: python: {brief(ref)} must read 'package.module:Class' or "
                          "'file.py:Class'")
    return module, cls


def locate(ref, base_dir: Path, where: str) -> Path:
    """The source file of the module ``ref`` names (module docstring); a ConfigError naming
    ``where`` if it cannot be a component's."""
    module, cls = split(ref, where)
    if module.endswith(".py"):
        path = (base_dir / module).resolve()
        if not path.exists():
            raise ConfigError(f"{where}: python: {path} not found (the path is relative to "
                              "the system file)")
        _check_class(path, cls, where)
        return path
    parts = module.split(".")
    if not all(p.isidentifier() for p in parts):
        raise ConfigError(f"{where}: python: {brief(module)} is not a module name")
    if "__main__" in parts:
        raise ConfigError(f"{where}: python: {brief(module)} is a program entry (a __main__ "
                          "module runs a command line when imported), not a component; name "
                          "the module that defines the class")
    if parts[0] in sys.stdlib_module_names:
        raise ConfigError(f"{where}: python: {brief(module)} is a standard-library module, not "
                          "a component")
    path = _module_file(parts, where)
    _check_class(path, cls, where)
    return path


def _module_file(parts: list[str], where: str) -> Path:
    name = ".".join(parts)
    missing = ConfigError(f"{where}: python: no module {brief(name)} can be imported (install "
                          "its package, or give a file: 'path/to/file.py:Class')")
    try:
        spec = importlib.util.find_spec(parts[0])  # a top-level name: nothing is imported
        for i in range(1, len(parts)):
            locations = getattr(spec, "submodule_search_locations", None)
            if spec is None or locations is None:
                raise missing
            spec = importlib.machinery.PathFinder.find_spec(".".join(parts[:i + 1]),
                                                            list(locations))
    except (ImportError, ValueError):
        raise missing from None
    origin = getattr(spec, "origin", None)
    if spec is None:
        raise missing
    if not origin or not origin.endswith(".py"):
        raise ConfigError(f"{where}: python: {brief(name)} is not a module of Python source "
                          f"({origin or 'a namespace package'}); name the module that defines "
                          "the class")
    return Path(origin).resolve()


def _check_class(path: Path, cls: str, where: str) -> None:
    """``path`` parses and defines (or imports) ``cls`` at its top level."""
    tree = parse(path, where)
    if cls not in _top_level_names(tree.body):
        raise ConfigError(f"{where}: python: {path} defines no class {cls} at its top level")


def parse(path: Path, where: str) -> ast.Module:
    """A Python source file's syntax tree (reading and parsing run none of it)."""
    from cosim.reading import read_regular

    try:
        data = read_regular(path, MAX_SOURCE_BYTES, "component module")
    except ConfigError as exc:
        raise ConfigError(f"{where}: python: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{where}: python: {path} cannot be read ({exc.strerror})") from None
    try:
        return ast.parse(data, str(path))
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        line = getattr(exc, "lineno", None)
        raise ConfigError(f"{where}: python: {path}{f' line {line}' if line else ''} is not "
                          f"valid Python ({type(exc).__name__})") from None


def _top_level_names(body: list) -> set[str]:
    """Names a module binds at its top level (in ``if``/``try`` blocks too)."""
    names: set[str] = set()
    for node in body:
        if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            names.add(node.name)
        elif isinstance(node, ast.Import | ast.ImportFrom):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign | ast.AugAssign) and isinstance(node.target,
                                                                            ast.Name):
            names.add(node.target.id)
        for block in ("body", "orelse", "finalbody"):
            if isinstance(node, ast.If | ast.Try) and getattr(node, block, None):
                names |= _top_level_names(getattr(node, block))
        for handler in getattr(node, "handlers", None) or []:
            names |= _top_level_names(handler.body)
    return names


def origin(name: str) -> Path | None:
    """The source file of module ``name``, found as ``locate`` finds it (nothing imported);
    None if it has none."""
    try:
        return _module_file(name.split("."), "")
    except ConfigError:
        return None
