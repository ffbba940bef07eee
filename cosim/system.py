"""System files: components (FMU and parameters) and connections, checked before anything runs.

A system file is YAML data::

    contracts: ../contracts/loop.yaml         # optional: what each slot must expose
    components:
      sensor: {fmu: ../build/fmus/LidarSensor.fmu, parameters: {od: 0.0}}
      pid: {python: fmus.lidar_esc_pid:SpeedController}   # a Python class, in-process
      carrier: {fmu: Integrator.fmu, variables: {v_x: In1, x: Out1}}  # the slot's names
      esc: {system: my_esc.yaml}                          # a subsystem (cosim.subsystem)
      ...
    connections:
      - sensor.R -> esc.R
    seeds: [sensor.seed]        # parameters that receive the scenario's seed

FMU paths, ``python:`` files, subsystem files and the contracts file are relative to the
system file. A ``variables:`` map names the component's own variables (``In1``) by the slot's
names (``v_x``): its model description is renamed once, here, so everything after (connections,
contracts, scenarios, results columns) sees only the slot's names. Each connection joins an
output to an input of a connectable type and of units one conversion joins (``cosim.units``),
optionally through a factor and offset (``'a.y -> b.u': {factor: 0.5}``, ``cosim.transforms``);
a Real without a unit on either end connects with a warning. How the pieces become one flat
list of components and connections: ``cosim.assembly``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from cosim.assembly import assemble
from cosim.bases import replaced, swap_entry, system_document
from cosim.connections import connection_list, parse_connection
from cosim.contracts import load_contracts, unit_definitions
from cosim.entries import load_entry
from cosim.errors import ConfigError, SystemNote, brief, suggest
from cosim.specs import SystemSpec
from cosim.yamlfile import check_name, file_value


def load_system(path: str | Path, swaps: dict[str, str] | None = None,
                check_contracts: bool = True, import_python: bool = True) -> SystemSpec:
    """A system file, checked; ``swaps`` replaces components' implementations by instance
    name with an FMU path or a subsystem file (relative to the working folder) or
    ``python:module:Class``, by the rule of ``cosim.bases.replaced``.
    ``check_contracts=False`` loads a system whose components miss their slots (to list the
    gaps). ``import_python=False`` imports no ``python:`` module: each is located and read
    without running it (``cosim.python_source``), and what its variables would decide is
    listed in ``unchecked`` instead of checked."""
    path = Path(path)
    notes: list[str] = []
    doc, homes, comp_homes, kept = system_document(path, [])
    comps = doc.get("components") or {}
    if not comps:
        raise ConfigError(f"{path}: 'components' must map instance names to {{fmu: ...}}")
    for name, source in (swaps or {}).items():
        if name not in comps:
            raise ConfigError(f"swap {brief(name)}: {path} has no component of that name"
                              + suggest(str(name), comps, "components"))
        comps[name], kept[name] = replaced(comps[name], swap_entry(source))
        comp_homes[name] = Path.cwd() / "swap"  # a swapped path is relative to where you are
    contracts = None
    if doc.get("contracts") is not None:
        home = homes["contracts"]
        if not isinstance(doc["contracts"], str) or not doc["contracts"]:
            raise ConfigError(f"{home}: 'contracts' must be the contracts file's path, "
                              "relative to this file")
        contracts = load_contracts(
            (home.parent / file_value(doc["contracts"], f"{home}: contracts")).resolve())
    units = unit_definitions(contracts)  # what a subsystem file's connector units mean
    members = {}
    for name, spec in comps.items():
        check_name(name, f"{comp_homes[name]}: components")
        members[str(name)] = load_entry(str(name), spec, comp_homes[name], 0,
                                        kept.get(name, ()), notes, units, import_python)
    lists = {key: _list_of_str(doc, key, homes[key]) for key in ("seeds", "order")}
    lists["connections"] = connection_list(doc, homes["connections"])
    connections = [parse_connection(t, f"{homes['connections']}: connections[{i}]")
                   for i, t in enumerate(lists["connections"])]
    seeds = [(s, f"{homes['seeds']}: seeds") for s in lists["seeds"]]
    system = assemble(path, members, connections, seeds, lists["order"] or None, contracts,
                      check_contracts)
    for note in notes:
        system.notes.append(note)
        warnings.warn(note, SystemNote, stacklevel=2)
    return system


_LIST_EXAMPLES = {"connections": "['sensor.R -> esc.R']", "seeds": "[sensor.seed]",
                  "order": "[sensor, ei, esc]"}


def _list_of_str(doc: dict, key: str, path: Path) -> list[str]:
    value = doc.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{path}: '{key}' must be a list of strings, like "
                          f"{_LIST_EXAMPLES[key]}")
    return value
