"""One entry of a system's or a subsystem's ``components``: an FMU (``fmu:``), a Python class
(``python:``) or a subsystem (``system:``), with its parameters, slot and ``variables`` map."""

from __future__ import annotations

from functools import partial
from pathlib import Path

from cosim.errors import ConfigError, brief
from cosim.fmufile import read_fmu
from cosim.specs import ComponentSpec
from cosim.subsystem import Subsystem, load_subsystem
from cosim.varmap import apply_map, check_map
from cosim.yamlfile import check_keys, file_value

COMPONENT_KEYS = {"fmu", "python", "system", "parameters", "slot", "variables"}
IMPLEMENTATIONS = ("fmu", "python", "system")  # what runs a box: exactly one per entry


def load_entry(name: str, spec, path: Path, depth: int = 0, kept=(), notes=None, units=(),
               import_python: bool = True):
    """One entry of ``components`` (of a system or a subsystem file ``path``): an FMU, a
    Python class or a subsystem (``system: FILE``), under its flattened ``name``, with its
    parameters, slot and ``variables`` map. Parameters in ``kept`` (carried over from a
    replaced entry) that it has no variable of are dropped, each with a line in ``notes``.
    ``units``: the definitions of the unit names a subsystem file gives its connectors (the
    system's contracts'). ``import_python``: as ``load_system``'s."""
    where = f"{path}: components.{_local(name)}"
    if not isinstance(spec, dict) or sum(k in spec for k in IMPLEMENTATIONS) != 1:
        raise ConfigError(f"{where}: needs one of 'fmu: PATH', 'python: module:Class' or "
                          "'system: FILE.yaml'")
    check_keys(spec, COMPONENT_KEYS, where)
    params = spec.get("parameters") or {}
    if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
        raise ConfigError(f"{where}.parameters: must map variable names to values, "
                          "like {od: 0.6}")
    slot = spec.get("slot")
    if slot is not None and not isinstance(slot, str):
        raise ConfigError(f"{where}.slot: must be a slot name of the contracts file")
    if "system" in spec:
        entry = _subsystem_entry(name, spec, path, where, depth, units, import_python)
    else:
        entry = load_component(name, spec, path, where, import_python)
    entry.slot = slot
    for var in [k for k in params if k in kept and not has_variable(entry, k)]:
        (notes if notes is not None else []).append(
            f"{where}: parameter {var} of the component it replaces is not a variable of "
            f"{entry.label}; dropped")
        params = {k: v for k, v in params.items() if k != var}
    _set_parameters(entry, dict(params), f"{where}.parameters")
    return entry


def _local(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def has_variable(entry, var: str) -> bool:
    if isinstance(entry, Subsystem):
        return _inner_end(entry, var) is not None
    if not entry.imported:  # its variables are unknown: nothing is dropped
        return True
    return any(v.name == var for v in entry.model.modelVariables)


def _inner_end(sub, ref: str):
    """(real component, variable) list for a subsystem parameter 'ctrl.k' or 'R', or None."""
    head, dot, rest = ref.partition(".")
    if not dot:
        conn = sub.connectors.get(head)
        return list(conn.ends) if conn else None
    member = sub.members.get(f"{sub.name}.{head}")
    if member is None or not rest:
        return None
    if isinstance(member, Subsystem):
        return _inner_end(member, rest)
    return [(member.name, rest)] if has_variable(member, rest) else None


def _set_parameters(entry, params: dict, where: str) -> None:
    """A component keeps its parameters; a subsystem's go to the real components they name
    ('ctrl.k': its component ctrl's k; 'R': what its input connector R feeds)."""
    if not isinstance(entry, Subsystem):
        entry.parameters = params
        return
    for ref, value in params.items():
        targets = _inner_end(entry, ref)
        if targets is None:
            raise ConfigError(f"{where}: {brief(ref)} names no connector of {entry.label} and "
                              "no variable of its components (write COMPONENT.VARIABLE)")
        for comp, var in targets:
            _real_member(entry, comp).parameters[var] = value


def _real_member(sub, name: str):
    for m in sub.members.values():
        if m.name == name:
            return m
        if isinstance(m, Subsystem) and name.startswith(m.name + "."):
            return _real_member(m, name)
    raise KeyError(name)


def _subsystem_entry(name: str, spec: dict, path: Path, where: str, depth: int, units=(),
                     import_python: bool = True):
    if "variables" in spec:
        raise ConfigError(f"{where}.variables: a subsystem names its own connectors; it takes "
                          "no map")
    if not isinstance(spec["system"], str) or not spec["system"]:
        raise ConfigError(f"{where}.system: must be the subsystem file's path, relative to "
                          "this file")
    file_value(spec["system"], f"{where}.system")
    return load_subsystem(name, (path.parent / spec["system"]).resolve(), depth,
                          partial(load_entry, units=units, import_python=import_python), units)


def load_component(name: str, spec, path: Path, where: str | None = None,
                   import_python: bool = True) -> ComponentSpec:
    """An FMU (``fmu: PATH``) or an in-process Python class (``python: module:Class``) entry,
    its ``variables`` map applied."""
    where = where or f"{path}: components.{name}"
    mapping = check_map(spec.get("variables") or {}, f"{where}.variables")
    if "python" in spec:
        if isinstance(spec["python"], str):
            file_value(spec["python"], f"{where}.python")
        c = python_component(name, spec["python"], path.parent, where,
                             import_python=import_python)
    else:
        if not isinstance(spec["fmu"], str) or not spec["fmu"]:
            raise ConfigError(f"{where}.fmu: must be the FMU's path, relative to this file")
        file_value(spec["fmu"], f"{where}.fmu")
        fmu = (path.parent / spec["fmu"]).resolve()
        c = fmu_component(name, fmu, where)
    if c.imported:  # a class not imported has no variables to map yet
        c.model = apply_map(c.model, mapping, f"{where}.variables", c.label)
    c.variables = mapping
    return c


def fmu_component(name: str, fmu: Path, where: str, model=None) -> ComponentSpec:
    """An FMU component of the file ``fmu`` (resolved), its model description read (unless
    given: ``model``)."""
    from cosim.component import FMU

    c = ComponentSpec(name, fmu, source=fmu, kind=FMU)
    c.model = model or read_fmu(fmu, where)
    return c


def python_component(name: str, ref, base_dir: Path, where: str, parameters: dict | None = None,
                     slot: str | None = None, import_python: bool = True) -> ComponentSpec:
    """A ``python: module:Class`` component: the class imported, its model description read
    (or, with ``import_python=False``, only its file located and read, nothing run)."""
    from cosim.python_component import PYTHON, load_class, model_description

    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{where}.python: must read 'package.module:Class' or 'file.py:Class'")
    if not import_python:
        from cosim.python_source import locate

        return ComponentSpec(name, None, parameters or {}, python=ref,
                             source=locate(ref, base_dir, f"{where}.python"), slot=slot,
                             kind=PYTHON)
    cls, source = load_class(ref, base_dir, f"{where}.python")
    c = ComponentSpec(name, None, parameters or {}, python=ref, python_class=cls,
                      source=source, slot=slot, kind=PYTHON)
    c.model = model_description(cls, name, f"{where}.python")
    return c
