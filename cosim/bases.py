"""A system derived from another (``base: FILE``) and a swapped component (``--swap``): the
base chain merged into one document, each component replaced by one rule (``replaced``)."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import ConfigError
from cosim.yamlfile import check_keys, file_value, load_yaml

SYSTEM_KEYS = {"base", "components", "connections", "seeds", "order", "contracts"}
MAX_BASES = 8  # a system derived from a system ... this deep at most


def swap_entry(source: str) -> dict:
    """The entry a ``--swap`` source stands for: python:module:Class, a subsystem file
    (.yaml, .yml) or an FMU."""
    text = str(source)
    if text.startswith("python:"):
        return {"python": text.partition(":")[2]}
    key = "system" if Path(text).suffix.lower() in (".yaml", ".yml") else "fmu"
    return {key: str(Path(text).resolve())}


def replaced(old, new) -> tuple[dict, tuple[str, ...]]:
    """The one rule by which a derived system's entry (``base:``) and a ``--swap`` replace a
    component: the box keeps its role, its implementation goes.

    The new entry brings its implementation (``fmu``, ``python`` or ``system``) and its own
    ``variables`` map (a map names one implementation's variables, so the old one goes); it
    keeps the old entry's ``slot`` and ``parameters``, under its own where it gives them.
    Returns the entry and the names of the kept parameters: a kept one the new component has
    no variable of is dropped with a note (it set the old implementation)."""
    if not isinstance(old, dict) or not isinstance(new, dict):
        return new, ()
    entry = {k: v for k, v in new.items()}
    if "slot" not in entry and "slot" in old:
        entry["slot"] = old["slot"]
    params = old.get("parameters")
    if not isinstance(params, dict) or not params:
        return entry, ()
    mine = new.get("parameters") or {}
    if not isinstance(mine, dict):
        return entry, ()
    entry["parameters"] = {**params, **mine}
    return entry, tuple(k for k in params if k not in mine)


def system_document(path: Path, chain: list[Path]) -> tuple[dict, dict, dict, dict]:
    """The system document with its ``base`` chain merged, for each key and each component
    the file that gave it (its relative paths are relative to that file), and each replaced
    component's kept parameters (``replaced``).

    A system with ``base: FILE`` takes everything from that system; each key it gives replaces
    the base's, except ``components``, whose entries replace the base's one by one (so a swap
    is one line)."""
    doc = load_yaml(path)
    check_keys(doc, SYSTEM_KEYS, str(path))
    here = path.resolve()
    if here in chain:
        raise ConfigError(f"{chain[-1]}: 'base' leads back to {path}, a loop")
    if len(chain) > MAX_BASES:
        raise ConfigError(f"{path}: its 'base' chain is more than {MAX_BASES} files deep")
    merged, homes, comp_homes, kept = {}, {}, {}, {}
    if doc.get("base") is not None:
        if not isinstance(doc["base"], str) or not doc["base"]:
            raise ConfigError(f"{path}: 'base' must be a system file's path, relative to this "
                              "file")
        file_value(doc["base"], f"{path}: base")
        merged, homes, comp_homes, kept = system_document(
            (path.parent / doc["base"]).resolve(), [*chain, here])
    comps = doc.get("components")
    if comps is not None and not isinstance(comps, dict):
        raise ConfigError(f"{path}: 'components' must map instance names to {{fmu: ...}}")
    merged_comps = dict(merged.get("components") or {})
    for name, spec in (comps or {}).items():
        if name in merged_comps:
            merged_comps[name], kept[name] = replaced(merged_comps[name], spec)
        else:
            merged_comps[name] = spec
        comp_homes[name] = path
    for key in SYSTEM_KEYS - {"base", "components"}:
        if key in doc:
            merged[key] = doc[key]
            homes[key] = path
        homes.setdefault(key, path)
    merged["components"] = merged_comps
    return merged, homes, comp_homes, kept
