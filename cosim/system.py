"""System files: components (FMU and parameters) and connections, checked before anything runs.

A system file is YAML data::

    contracts: ../contracts/loop.yaml         # optional: what each slot must expose
    components:
      sensor: {fmu: ../build/fmus/LidarSensor.fmu, parameters: {od: 0.0}}
      pid: {python: fmus.lidar_esc_pid:SpeedController}   # a Python class, in-process
      carrier: {fmu: my_carrier.fmu, slot: carrier}       # slot: default, the instance name
      ...
    connections:
      - sensor.R -> esc.R
    seeds: [sensor.seed]        # parameters that receive the scenario's seed

FMU paths, ``python:`` files and the contracts file are relative to the system file. Each
connection joins an output to an input of a connectable type and the same unit
(``cosim.units``); a Real without a unit on either end connects with a warning.
"""

from __future__ import annotations

import difflib
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cosim.errors import ConfigError, brief, exhausted, suggest
from cosim.fmitypes import connectable, int_range, kind, unsupported


class SystemWarning(UserWarning):
    """Something the master accepts but cannot check (a connection without units)."""


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str

    def __str__(self) -> str:
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass
class ComponentSpec:
    name: str
    fmu: Path | None  # None for a python: component
    parameters: dict = field(default_factory=dict)
    model: object = None  # fmpy ModelDescription, read during validation
    python: str | None = None  # 'module:Class' or 'file.py:Class'
    python_class: type | None = None
    source: Path | None = None  # the file that holds its code: the FMU, or the module's file
    slot: str | None = None
    origin: str | None = None  # where the FMU came from, if not ``fmu`` (an SSP's member)

    @property
    def fmi(self) -> int:
        return 3 if str(getattr(self.model, "fmiVersion", "2")).startswith("3") else 2

    @property
    def imported(self) -> bool:
        """False for a python: component located but not imported (``import_python=False``):
        its variables are unknown, so nothing about them can be checked."""
        return self.model is not None

    @property
    def label(self) -> str:
        """How messages name what runs it: the FMU's file name or 'python:module:Class'."""
        return self.fmu.name if self.fmu is not None else f"python:{self.python}"

    def variable(self, var: str, where: str):
        variables = {v.name: v for v in self.model.modelVariables}
        if var not in variables:
            raise ConfigError(f"{where}: {self.name} ({self.label}) has no variable {brief(var)}"
                              + suggest(var, variables, "variables"))
        why = unsupported(variables[var])
        if why:
            raise ConfigError(f"{where}: {self.name}.{var} ({self.label}) is {why}, which "
                              "the master does not exchange")
        return variables[var]


@dataclass
class SystemSpec:
    path: Path
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    seeds: list[tuple[str, str]]
    order: list[str] | None = None
    contracts: dict | None = None  # slot name -> cosim.contracts.Slot
    warnings: list[str] = field(default_factory=list)  # one line each, for the user
    unchecked: list[str] = field(default_factory=list)  # what a component not imported hides


MAX_YAML_BYTES = 10 * 1024 * 1024  # no scenario, system or sweep file is anywhere near this
MAX_YAML_NODES = 200_000  # values, before and after alias expansion: a bomb is never built
# An instance name: an identifier of at most 64 characters (letters, digits, '_', not
# starting with a digit), so it reads the same in 'instance.variable', in a CSV column, in a
# folder name and in an SSD, and can never name a path.
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
# YAML 1.2's floats (1e-2, 1.0e9, .5): PyYAML's 1.1 resolver reads 1e-2 as a string.
_FLOAT_1_2 = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$"
                        r"|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$")


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, duplicate keys refused, the number of values bounded
    while composing (so a huge list is refused before it is built) and after alias expansion,
    and a value that cannot be built (a 5,000-digit integer, a 13th month) named by its line
    and key."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._nodes = 0
        self._keys: dict[int, str] = {}  # id(value node) -> its key, for messages

    def compose_node(self, parent, index):
        self._nodes += 1
        if self._nodes > MAX_YAML_NODES:
            raise ConfigError(f"more than {MAX_YAML_NODES} values; refusing it (a scenario, "
                              "system or sweep file holds a few hundred)")
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = {}
        own = [k for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge"]
        self.flatten_mapping(node)  # merge keys (<<) may be overridden: only own keys count
        for key_node in own:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: duplicate key "
                                  f"{brief(key)} (first at line {seen[key] + 1})")
            if isinstance(key, str | int | float | bool):
                seen[key] = key_node.start_mark.line
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                self._keys[id(value_node)] = key_node.value
        return super().construct_mapping(node, deep)

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as exc:
            if isinstance(exc, ConfigError):
                raise
            key = self._keys.get(id(node))
            what = f"key {brief(key)}: " if key is not None else ""
            shown = brief(node.value) if isinstance(node, yaml.ScalarNode) else "a value"
            raise ConfigError(f"line {node.start_mark.line + 1}: {what}cannot read {shown} "
                              f"({str(exc).split(';')[0][:80]})") from None


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_1_2,
                              list("-+0123456789."))


def _expanded_size(node, memo: dict) -> int:
    """Nodes the document holds once every alias is expanded (linear time, memoized)."""
    key = id(node)
    if key not in memo:
        memo[key] = 1  # a cycle counts once
        if isinstance(node, yaml.SequenceNode):
            memo[key] = 1 + sum(_expanded_size(n, memo) for n in node.value)
        elif isinstance(node, yaml.MappingNode):
            memo[key] = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo)
                                for k, v in node.value)
    return memo[key]


def _safe_load(text: str):
    # Each value but the first needs a separator (',', ':', '- ' or a new line): a text with
    # more of them than the limit allows values would be refused while composing, but only
    # after a pure-Python parse of all of them; this is the same refusal, at C speed.
    separators = text.count(",") + text.count(":") + text.count("\n")
    if separators > 4 * MAX_YAML_NODES:
        raise ConfigError(f"more than {MAX_YAML_NODES} values (it has {separators} separators); "
                          "refusing it (a scenario, system or sweep file holds a few hundred)")
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node, {}) > MAX_YAML_NODES:
            raise ConfigError(f"more than {MAX_YAML_NODES} values once its aliases are "
                              "expanded; refusing it")
        return loader.construct_document(node)
    finally:
        loader.dispose()


def file_value(value, where: str) -> str:
    """A file name from a YAML value: text without NUL or control characters."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: must be a file name, got {brief(value)}")
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ConfigError(f"{where}: the file name {brief(value)} holds a control character "
                          "(a NUL byte, an escape); file names cannot")
    return value


def check_name(name, where: str) -> str:
    """An instance name (``NAME``); anything else is refused before it names a folder."""
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ConfigError(f"{where}: instance name {brief(name)} must be letters, digits and "
                          "'_', not starting with a digit, at most 64 characters")
    return name


def load_yaml(path: Path) -> dict:
    from cosim.reading import read_regular

    try:
        doc = _safe_load(read_regular(path, MAX_YAML_BYTES, "scenario, system or sweep file"
                                      ).decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except ConfigError as exc:
        text = str(exc)
        raise ConfigError(text if text.startswith(str(path)) else f"{path}: {text}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a scenario, system or sweep "
                          "file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{path}:{where}: YAML syntax error: {problem}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys to values")
    return doc


def check_keys(doc: dict, valid: set[str], where: str) -> None:
    if doc and not any(key in valid or difflib.get_close_matches(str(key)[:60], valid)
                       for key in doc):
        # Not the kind of file expected (a password file, say): name none of its contents.
        raise ConfigError(f"{where}: none of its {len(doc)} top-level keys is one of "
                          f"{', '.join(sorted(valid))}; is this the right file?")
    for key in doc:
        if key not in valid:
            raise ConfigError(f"{where}: unknown key {brief(key)}"
                              + suggest(str(key)[:60], valid, "keys"))


def split_ref(ref: str, where: str) -> tuple[str, str]:
    parts = str(ref).strip().split(".", 1)
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"{where}: {brief(ref)} must be 'instance.variable'")
    return parts[0], parts[1]


def parse_connection(text: str, where: str) -> Connection:
    if not isinstance(text, str) or "->" not in text:
        raise ConfigError(f"{where}: connection {brief(text)} must read 'a.out -> b.in'")
    left, right = (s.strip() for s in text.split("->", 1))
    return Connection(*split_ref(left, where), *split_ref(right, where))


def read_fmu(path: Path, where: str):
    """The FMU's model description, once the archive and its XML passed ``cosim.archive``."""
    from cosim.archive import check_xml, check_zip, read_member

    if not path.exists():
        raise ConfigError(f"{where}: FMU {path} not found (build it there first, or fix the path, "
                          "which is relative to the system file)")
    check_zip(path, where, "FMU")
    xml = read_member(path, "modelDescription.xml", f"{where}: {path}")
    if xml is None:
        raise ConfigError(f"{where}: {path} has no modelDescription.xml; it is not an FMU")
    check_xml(xml, f"{where}: {path}: modelDescription.xml")
    try:
        from cosim.component import read_model

        md = read_model(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
        limit = exhausted(exc)  # a limit of this process (too many open files), not the FMU's
        if limit is not None:
            raise OSError(limit.errno, limit.strerror, str(path)) from None
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"{where}: {path} has an invalid modelDescription.xml: {first}") from None
    if md.fmiVersion == "1.0":
        raise ConfigError(f"{where}: {path} is an FMI 1.0 FMU; the master runs FMI 2.0 and 3.0 "
                          "co-simulation FMUs, whose Initialization Mode, FMU state and reset "
                          "its initial-value propagation, checkpoints and instance reuse need; "
                          "export the model as FMI 2.0 or 3.0, or run it alone with "
                          "fmpy.simulate_fmu")
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        lacks = ", without co-simulation" if md.fmiVersion in ("2.0", "3.0") else ""
        raise ConfigError(f"{where}: {path} is not an FMI 2.0 or 3.0 co-simulation FMU (it is "
                          f"FMI {md.fmiVersion}{lacks})")
    return md  # its binary is checked where it is loaded (``check_binary``): info needs none


def binary_member(md) -> tuple[str, str]:
    """(the platform, the archive member of the shared library) FMPy loads for ``md`` here."""
    import fmpy

    fmi3 = str(md.fmiVersion).startswith("3")
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    suffix = fmpy.sharedLibraryExtension
    return platform, f"binaries/{platform}/{md.coSimulation.modelIdentifier}{suffix}"


def check_binary(path: Path, md, where: str) -> None:
    """The FMU holds a binary for this platform (before it is extracted and loaded)."""
    import zipfile

    platform, member = binary_member(md)
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    if member not in names:
        built = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]})
        has = f"it has binaries for {', '.join(built)} only" if built else "it has no binaries"
        raise ConfigError(f"{where}: {path} has no binary for this platform ({platform}: "
                          f"{member}); {has}; build it for {platform}")


COMPONENT_KEYS = {"fmu", "python", "parameters", "slot"}


SYSTEM_KEYS = {"base", "components", "connections", "seeds", "order", "contracts"}
MAX_BASES = 8  # a system derived from a system ... this deep at most


def load_system(path: str | Path, swaps: dict[str, str] | None = None,
                check_contracts: bool = True, import_python: bool = True) -> SystemSpec:
    """A system file, checked; ``swaps`` replaces components' implementations by instance
    name with an FMU path (relative to the working folder) or ``python:module:Class``,
    keeping their parameters and slot. ``check_contracts=False`` loads a system whose
    components miss their slots (to list the gaps). ``import_python=False`` imports no
    ``python:`` module: each is located and read without running it
    (``cosim.python_source``), and what its variables would decide is listed in
    ``unchecked`` instead of checked."""
    path = Path(path)
    doc, homes, comp_homes = _system_document(path, [])
    comps = doc.get("components") or {}
    if not comps:
        raise ConfigError(f"{path}: 'components' must map instance names to {{fmu: ...}}")
    for name, source in (swaps or {}).items():
        if name not in comps:
            raise ConfigError(f"swap {brief(name)}: {path} has no component of that name"
                              + suggest(str(name), comps, "components"))
        entry = {k: v for k, v in comps[name].items() if k in ("parameters", "slot")} \
            if isinstance(comps[name], dict) else {}
        kind_, _, ref = str(source).partition(":") if str(source).startswith("python:") \
            else ("fmu", "", str(Path(source).resolve()))
        comps[name] = {**entry, kind_: ref}
        comp_homes[name] = Path.cwd() / "swap"  # a swapped path is relative to where you are
    components = {}
    for name, spec in comps.items():
        check_name(name, f"{comp_homes[name]}: components")
        c = load_component(str(name), spec, comp_homes[name], import_python)
        components[c.name] = c
    lists = {key: _list_of_str(doc, key, homes[key]) for key in ("connections", "seeds", "order")}
    connections = [parse_connection(t, f"{homes['connections']}: connections[{i}]")
                   for i, t in enumerate(lists["connections"])]
    seeds = [split_ref(s, f"{homes['seeds']}: seeds") for s in lists["seeds"]]
    contracts = None
    if doc.get("contracts") is not None:
        home = homes["contracts"]
        if not isinstance(doc["contracts"], str) or not doc["contracts"]:
            raise ConfigError(f"{home}: 'contracts' must be the contracts file's path, "
                              "relative to this file")
        from cosim.contracts import load_contracts

        contracts = load_contracts(
            (home.parent / file_value(doc["contracts"], f"{home}: contracts")).resolve())
    system = SystemSpec(path, components, connections, seeds, lists["order"] or None,
                        contracts)
    validate_system(system)
    if check_contracts:
        check_slots(system)
    return system


def _system_document(path: Path, chain: list[Path]) -> tuple[dict, dict, dict]:
    """The system document with its ``base`` chain merged, and for each key and each
    component the file that gave it (its relative paths are relative to that file).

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
    merged, homes, comp_homes = {}, {}, {}
    if doc.get("base") is not None:
        if not isinstance(doc["base"], str) or not doc["base"]:
            raise ConfigError(f"{path}: 'base' must be a system file's path, relative to this "
                              "file")
        file_value(doc["base"], f"{path}: base")
        merged, homes, comp_homes = _system_document((path.parent / doc["base"]).resolve(),
                                                     [*chain, here])
    comps = doc.get("components")
    if comps is not None and not isinstance(comps, dict):
        raise ConfigError(f"{path}: 'components' must map instance names to {{fmu: ...}}")
    merged_comps = dict(merged.get("components") or {})
    for name, spec in (comps or {}).items():
        merged_comps[name] = spec
        comp_homes[name] = path
    for key in SYSTEM_KEYS - {"base", "components"}:
        if key in doc:
            merged[key] = doc[key]
            homes[key] = path
        homes.setdefault(key, path)
    merged["components"] = merged_comps
    return merged, homes, comp_homes


def load_component(name: str, spec, path: Path, import_python: bool = True) -> ComponentSpec:
    """One entry of ``components``: an FMU (``fmu: PATH``) or an in-process Python class
    (``python: module:Class``), with its parameters and slot."""
    where = f"{path}: components.{name}"
    if not isinstance(spec, dict) or ("fmu" in spec) == ("python" in spec):
        raise ConfigError(f"{where}: needs either 'fmu: PATH' or 'python: module:Class'")
    check_keys(spec, COMPONENT_KEYS, where)
    params = spec.get("parameters") or {}
    if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
        raise ConfigError(f"{where}.parameters: must map variable names to values, "
                          "like {od: 0.6}")
    slot = spec.get("slot")
    if slot is not None and not isinstance(slot, str):
        raise ConfigError(f"{where}.slot: must be a slot name of the contracts file")
    if "python" in spec:
        if isinstance(spec["python"], str):
            file_value(spec["python"], f"{where}.python")
        return python_component(name, spec["python"], path.parent, where, dict(params), slot,
                                import_python)
    if not isinstance(spec["fmu"], str) or not spec["fmu"]:
        raise ConfigError(f"{where}.fmu: must be the FMU's path, relative to this file")
    file_value(spec["fmu"], f"{where}.fmu")
    fmu = (path.parent / spec["fmu"]).resolve()
    c = ComponentSpec(name, fmu, dict(params), source=fmu, slot=slot)
    c.model = read_fmu(fmu, where)
    return c


def python_component(name: str, ref, base_dir: Path, where: str, parameters: dict | None = None,
                     slot: str | None = None, import_python: bool = True) -> ComponentSpec:
    """A ``python: module:Class`` component: the class imported, its model description read
    (or, with ``import_python=False``, only its file located and read, nothing run)."""
    from cosim.python_component import load_class, model_description

    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{where}.python: must read 'package.module:Class' or 'file.py:Class'")
    if not import_python:
        from cosim.python_source import locate

        return ComponentSpec(name, None, parameters or {}, python=ref,
                             source=locate(ref, base_dir, f"{where}.python"), slot=slot)
    cls, source = load_class(ref, base_dir, f"{where}.python")
    c = ComponentSpec(name, None, parameters or {}, python=ref, python_class=cls,
                      source=source, slot=slot)
    c.model = model_description(cls, name, f"{where}.python")
    return c


_LIST_EXAMPLES = {"connections": "['sensor.R -> esc.R']", "seeds": "[sensor.seed]",
                  "order": "[sensor, ei, esc]"}


def _list_of_str(doc: dict, key: str, path: Path) -> list[str]:
    value = doc.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{path}: '{key}' must be a list of strings, like "
                          f"{_LIST_EXAMPLES[key]}")
    return value


def component(system: SystemSpec, name: str, where: str) -> ComponentSpec:
    if name not in system.components:
        raise ConfigError(f"{where}: unknown component {brief(name)}"
                          + suggest(name, system.components, "components"))
    return system.components[name]


def _a(word: str) -> str:
    """'an input', 'a local': the article English wants."""
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def validate_system(system: SystemSpec) -> None:
    """Every connection: both ends exist, output to input, same type; parameters exist."""
    where = str(system.path)
    fed: dict[tuple[str, str], object] = {}
    unitless: list[Connection] = []
    for conn in system.connections:
        w = f"{where}: connection '{conn}'"
        if (conn.dst, conn.dst_var) in fed:
            raise ConfigError(f"{w}: {conn.dst}.{conn.dst_var} is already fed by "
                              f"'{fed[(conn.dst, conn.dst_var)]}'; an input takes one source")
        fed[(conn.dst, conn.dst_var)] = conn
        hidden = [n for n in (conn.src, conn.dst) if not component(system, n, w).imported]
        if hidden:
            system.unchecked.append(f"connection '{conn}' ({hidden[0]} not imported)")
            continue
        src = component(system, conn.src, w).variable(conn.src_var, w)
        dst = component(system, conn.dst, w).variable(conn.dst_var, w)
        if src.causality != "output":
            raise ConfigError(f"{w}: {conn.src}.{conn.src_var} is {_a(src.causality)}, not an "
                              "output; connections run from an output to an input")
        if dst.causality != "input":
            raise ConfigError(f"{w}: {conn.dst}.{conn.dst_var} is {_a(dst.causality)}, not an "
                              "input; connections run from an output to an input")
        a, b = system.components[conn.src].fmi, system.components[conn.dst].fmi
        if not connectable(src.type, dst.type, a, b):
            note = ("an FMI 3 Enumeration holds 64 bits, an FMI 2 one 32" if "Enumeration" in
                    (src.type, dst.type) and a != b else "an FMI 2 Real connects to an FMI 3 "
                    "Float64, an Integer to an Int32")
            raise ConfigError(f"{w}: type mismatch, {src.type} -> {dst.type} ({note})")
        unitless += _check_units(system, conn, src, dst, w)
    if unitless:
        shown = ", ".join(f"'{c}'" for c in unitless[:3]) + (" ..." if len(unitless) > 3 else "")
        system.warnings.append(f"{where}: {len(unitless)} connection(s) join a Real that "
                               f"declares no unit, so their units are not checked: {shown}")
        warnings.warn(system.warnings[-1], SystemWarning, stacklevel=2)
    for c in system.components.values():
        if not c.imported:
            system.unchecked += [f"components.{c.name}.parameters.{var}" for var in c.parameters]
            continue
        for var, value in c.parameters.items():
            check_settable(c, var, value, f"{where}: components.{c.name}.parameters", initial=True)
    for comp, var in system.seeds:
        c = component(system, comp, f"{where}: seeds")
        if not c.imported:
            system.unchecked.append(f"seeds: {comp}.{var}")
            continue
        check_settable(c, var, 0, f"{where}: seeds", initial=True)
    if system.order:
        for name in system.order:
            component(system, name, f"{where}: order")
    _check_once_per_process(system)


def _check_once_per_process(system: SystemSpec) -> None:
    """Two instances of an FMU that declares canBeInstantiatedOnlyOncePerProcess cannot run."""
    seen: dict[Path, str] = {}
    for c in system.components.values():
        cs = getattr(c.model, "coSimulation", None)
        if c.fmu is None or not getattr(cs, "canBeInstantiatedOnlyOncePerProcess", False):
            continue
        if c.fmu in seen:
            raise ConfigError(f"{system.path}: components {seen[c.fmu]} and {c.name} are both "
                              f"{c.fmu.name}, which can be instantiated only once per process "
                              "(its modelDescription says so); give each its own FMU")
        seen[c.fmu] = c.name


def _check_units(system: SystemSpec, conn: Connection, src, dst, w: str) -> list[Connection]:
    """Refuses different units; returns [conn] if an end declares no unit."""
    from cosim.units import same_unit, unit_of

    a, b = unit_of(src), unit_of(dst)
    if kind(src.type) != "Real":
        return []
    if a is None or b is None:
        return [conn]
    if not same_unit(a, system.components[conn.src].model, b,
                     system.components[conn.dst].model):
        raise ConfigError(f"{w}: unit mismatch, {conn.src}.{conn.src_var} is in {a} and "
                          f"{conn.dst}.{conn.dst_var} in {b}; connect variables of one unit")
    return []


def slot_of(system: SystemSpec, c: ComponentSpec) -> str | None:
    """The slot a component fills: its own ``slot:``, else the slot of its name, if any."""
    if c.slot is not None:
        return c.slot
    return c.name if system.contracts and c.name in system.contracts else None


def check_slots(system: SystemSpec) -> None:
    """Every component with a slot fulfils its contract (``cosim.contracts``); the first gap
    is the error."""
    from cosim.contracts import check

    for c in system.components.values():
        slot = slot_of(system, c)
        if slot is None:
            continue
        if not system.contracts or slot not in system.contracts:
            raise ConfigError(f"{system.path}: components.{c.name}.slot: no slot {brief(slot)}"
                              + (suggest(slot, system.contracts, "slots")
                                 if system.contracts else " (the system names no contracts)"))
        if not c.imported:
            system.unchecked.append(f"components.{c.name}: slot {slot}")
            continue
        gaps, _ = check(c, system.contracts[slot])
        if gaps:
            more = f" (and {len(gaps) - 1} more)" if len(gaps) > 1 else ""
            raise ConfigError(f"{system.path}: components.{c.name} ({c.label}) does not fulfil "
                              f"slot {slot}: {gaps[0]}{more}")


def check_settable(c: ComponentSpec, var: str, value, where: str, initial: bool) -> None:
    """A value may go to a parameter or input; mid-run only to tunable ones and inputs."""
    v = c.variable(var, where)
    if v.causality not in ("parameter", "input"):
        raise ConfigError(f"{where}: {c.name}.{var} is {_a(v.causality)}; only parameters and "
                          "inputs can be set")
    if not initial and v.causality == "parameter" and v.variability != "tunable":
        raise ConfigError(f"{where}: {c.name}.{var} is a {v.variability} parameter; it can only "
                          "be set before the run (put it under parameters)")
    coerce(v, value, f"{where}: {c.name}.{var}", c.fmi)




def declared_bound(v, side: str):
    """The variable's declared min or max (its own, else its declared type's), or None."""
    text = getattr(v, side, None)
    if text is None and getattr(v, "declaredType", None) is not None:
        text = getattr(v.declaredType, side, None)
    try:
        return None if text is None else float(text)
    except ValueError:
        return None


FLOAT32_MAX = 3.4028234663852886e38


def coerce(v, value, where: str, fmi: int = 2):
    """Convert a YAML or command-line value to the variable's FMI type (of FMI version
    ``fmi``), and check it against the type's domain (finite Reals, a Float32's range, each
    integer type's bits, an Enumeration's items) and the declared min and max."""
    try:
        if kind(v.type) == "Real":
            number = float(_numeral(value))
        elif kind(v.type) == "Integer":
            value = _numeral(value)
            if isinstance(value, str):
                value = int(value) if _INTEGER.fullmatch(value) else float(value)
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            number = int(value)
        elif kind(v.type) == "Boolean":
            return _boolean(value)
        else:
            if not isinstance(value, str | int | float) or isinstance(value, bool):
                raise ValueError
            return str(value)
    except (TypeError, ValueError, OverflowError):
        shown = str(value) if len(str(value)) <= 40 else str(value)[:40] + "..."
        raise ConfigError(f"{where}: {shown!r} is not a valid {v.type}") from None
    if isinstance(number, float) and not math.isfinite(number):
        raise ConfigError(f"{where}: {number!r} is not a finite Real")
    if v.type == "Float32" and abs(number) > FLOAT32_MAX:
        raise ConfigError(f"{where}: {number:g} does not fit an FMI Float32 (at most "
                          f"{FLOAT32_MAX:.8g} in size)")
    lo_int, hi_int = int_range(v.type, fmi)
    if isinstance(number, int) and not lo_int <= number <= hi_int:
        what = {"Integer": "an FMI Integer (32 bits, ",
                "Enumeration": f"an FMI {fmi} Enumeration ("}.get(v.type, f"an FMI {v.type} (")
        raise ConfigError(f"{where}: {number} does not fit {what}{lo_int} to {hi_int})")
    items = _items(v)
    if items and number not in items:
        shown = ", ".join(f"{name}={value}" for value, name in list(items.items())[:8])
        raise ConfigError(f"{where}: {number} is not one of the items of {v.name}'s "
                          f"enumeration ({shown})")
    lo, hi = declared_bound(v, "min"), declared_bound(v, "max")
    if (lo is not None and number < lo) or (hi is not None and number > hi):
        allowed = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ConfigError(f"{where}: {number:g} is outside the declared range {allowed} of "
                          f"{v.name}")
    return number


# A number as text: decimal digits, a point, an exponent (not Python's '1_000' or '0x10'),
# or the words a non-finite float is written with (refused next, as not finite).
_NUMERAL = re.compile(r"\s*[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\s*"
                      r"|\s*[-+]?(inf|infinity|nan)\s*", re.IGNORECASE)
_INTEGER = re.compile(r"\s*[-+]?\d+\s*")


def _numeral(value):
    """A number, or a text that is only a number; a bool, a list, None... is not one."""
    if isinstance(value, str):
        if not _NUMERAL.fullmatch(value):
            raise ValueError
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError
    return value


def _boolean(value) -> bool:
    """true/false, or 1/0 (as a number or a text): nothing else is a Boolean."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0"):
        return value.strip().lower() in ("true", "1")
    raise ValueError


def _items(v) -> dict[int, str]:
    """An Enumeration's items, value -> name (empty if it declares none)."""
    if v.type != "Enumeration" or getattr(v, "declaredType", None) is None:
        return {}
    out = {}
    for item in getattr(v.declaredType, "items", None) or []:
        try:
            out[int(item.value)] = item.name
        except (TypeError, ValueError):
            continue
    return out


def step_order(system: SystemSpec) -> list[str]:
    """Gauss-Seidel order: dependency order of the connections (Kahn); a cycle is broken at its
    component listed first in the system file. An explicit ``order`` wins."""
    if system.order:
        rest = [n for n in system.components if n not in system.order]
        return list(system.order) + rest
    names = list(system.components)
    deps = {n: {c.src for c in system.connections if c.dst == n and c.src != n} for n in names}
    order: list[str] = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and deps[n] <= set(order)]
        order.append(ready[0] if ready else next(n for n in names if n not in order))
    return order
