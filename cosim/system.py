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

import difflib
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cosim import cycles
from cosim.errors import ConfigError, Note, brief, exhausted, reason, suggest
from cosim.fmitypes import connectable, int_range, kind, unsupported
from cosim.interface import Kind


class SystemWarning(UserWarning):
    """Something the master accepts but cannot check (a connection without units)."""


class SystemNote(Note):
    """Something the master did as documented that the user should know of: a scenario's or
    a replaced component's value for a variable the new box does not have, dropped."""


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str
    transform: object = None  # cosim.transforms.Transform: a factor, units, a mapping
    delay: int = 0  # 1: the reader gets the value of the previous step (cosim.cycles)

    def __str__(self) -> str:
        return f"{_end(self.src, self.src_var)} -> {_end(self.dst, self.dst_var)}"


def _end(inst: str, var: str) -> str:
    """'sensor.R', or 'R' for a connector of the subsystem itself (instance '')."""
    return f"{inst}.{var}" if inst else var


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
    variables: dict = field(default_factory=dict)  # a map: slot's name -> the FMU's own name
    # What kind of box it is (cosim.component.FMU, cosim.python_component.PYTHON): everything
    # that differs between kinds, from its label to the factory of its instances.
    kind: Kind | None = None

    def __post_init__(self) -> None:
        if self.kind is None:
            raise TypeError(f"component {self.name}: a ComponentSpec needs its kind")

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
        return self.kind.label(self)

    def fmi_of(self, var: str) -> int:
        return self.fmi

    def own_name(self, var: str) -> str:
        """The FMU's (or class's) own name of a variable the map renamed, else ``var``."""
        return self.variables.get(var, var)

    def slot_name(self, own: str) -> str:
        """The slot's name of the FMU's own variable ``own`` (the map's), else ``own``."""
        return next((name for name, o in self.variables.items() if o == own), own)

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
    # What the master did that the user should know of (cosim.errors.Note): a value dropped
    # (SystemNote), a unit converted (cosim.transforms.UnitNote); one line each.
    notes: list[str] = field(default_factory=list)
    # The slot-level view (cosim.assembly): the top-level instances (components and
    # subsystems) and the connections between them as written, for contracts and exports.
    members: dict = field(default_factory=dict)
    links: list[Connection] = field(default_factory=list)
    subsystems: dict = field(default_factory=dict)  # flattened name -> cosim.subsystem.Subsystem
    # (subsystem, connector) -> the real (component, variable) ends it stands for
    aliases: dict[tuple[str, str], tuple[tuple[str, str], ...]] = field(default_factory=dict)
    # (instance, absent optional output) -> its slot's default; and the inputs it holds
    defaults: dict[tuple[str, str], object] = field(default_factory=dict)
    held: dict[tuple[str, str], object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.members:  # a flat system: its components are its instances
            self.members = dict(self.components)
            self.links = list(self.connections)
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


def parse_connection(text, where: str) -> Connection:
    """'a.out -> b.in', or {'a.out -> b.in': {factor: F, offset: O, convert: false, delay: 1}}
    (``cosim.transforms``, ``cosim.cycles``)."""
    from cosim.transforms import entry

    text, transform, delay = entry(text, where)
    if not isinstance(text, str) or "->" not in text:
        raise ConfigError(f"{where}: connection {brief(text)} must read 'a.out -> b.in', or "
                          "'a.out -> b.in': {factor: 0.5, offset: 0, delay: 1}")
    left, right = (s.strip() for s in text.split("->", 1))
    return Connection(*split_ref(left, where), *split_ref(right, where), transform, delay)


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
        from cosim.component import read_model_checked

        md, tolerated = read_model_checked(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
        limit = exhausted(exc)  # a limit of this process (too many open files), not the FMU's
        if limit is not None:
            raise OSError(limit.errno, limit.strerror, str(path)) from None
        raise ConfigError(f"{where}: {path} has an invalid modelDescription.xml: "
                          f"{reason(exc)}") from None
    if tolerated:
        more = f" (and {len(tolerated) - 1} more)" if len(tolerated) > 1 else ""
        warnings.warn(f"{where}: {path.name}: {tolerated[0]}{more}; such a unit is compared by "
                      "its name alone", SystemWarning, stacklevel=2)
    if md.fmiVersion == "1.0":
        raise ConfigError(f"{where}: {path} is an FMI 1.0 FMU; the master runs FMI 2.0 and 3.0 "
                          "co-simulation FMUs, whose Initialization Mode, FMU state and reset "
                          "its initial-value propagation, checkpoints and instance reuse need; "
                          "export the model as FMI 2.0 or 3.0, or run it alone with "
                          "fmpy.simulate_fmu")
    known = md.fmiVersion == "2.0" or FMI3_VERSION.fullmatch(str(md.fmiVersion))
    if not known or md.coSimulation is None:
        lacks = ", without co-simulation" if known else ""
        raise ConfigError(f"{where}: {path} is not an FMI 2.0 or 3.0 co-simulation FMU (it is "
                          f"FMI {md.fmiVersion}{lacks})")
    if known and md.fmiVersion != "2.0" and FMI3_VERSION.fullmatch(md.fmiVersion)[1] != "0":
        warnings.warn(f"{where}: {path} is FMI {md.fmiVersion}; the master runs it as FMI 3.0",
                      SystemWarning, stacklevel=2)
    return md  # its binary is checked where it is loaded (``check_binary``): info needs none


# Every fmiVersion the FMI 3.0 schema allows (fmi3ModelDescription.xsd): 3.0, 3.0.1 (Dymola's),
# 3.1-rc; a minor version other than 0 is run as 3.0, with a warning.
FMI3_VERSION = re.compile(r"3[.](0|[1-9][0-9]*)([.](0|[1-9][0-9]*))?(-.+)?")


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


COMPONENT_KEYS = {"fmu", "python", "system", "parameters", "slot", "variables"}
IMPLEMENTATIONS = ("fmu", "python", "system")  # what runs a box: exactly one per entry


SYSTEM_KEYS = {"base", "components", "connections", "seeds", "order", "contracts"}
MAX_BASES = 8  # a system derived from a system ... this deep at most


def load_system(path: str | Path, swaps: dict[str, str] | None = None,
                check_contracts: bool = True, import_python: bool = True) -> SystemSpec:
    """A system file, checked; ``swaps`` replaces components' implementations by instance
    name with an FMU path or a subsystem file (relative to the working folder) or
    ``python:module:Class``, by the rule of ``replaced``. ``check_contracts=False`` loads a
    system whose components miss their slots (to list the gaps). ``import_python=False``
    imports no ``python:`` module: each is located and read without running it
    (``cosim.python_source``), and what its variables would decide is listed in
    ``unchecked`` instead of checked."""
    from cosim.assembly import assemble

    path = Path(path)
    notes: list[str] = []
    doc, homes, comp_homes, kept = _system_document(path, [], notes)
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
        from cosim.contracts import load_contracts

        contracts = load_contracts(
            (home.parent / file_value(doc["contracts"], f"{home}: contracts")).resolve())
    from cosim.contracts import unit_definitions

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


def _system_document(path: Path, chain: list[Path],
                     notes: list[str]) -> tuple[dict, dict, dict, dict]:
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
        merged, homes, comp_homes, kept = _system_document(
            (path.parent / doc["base"]).resolve(), [*chain, here], notes)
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
    for var in [k for k in params if k in kept and not _has(entry, k)]:
        (notes if notes is not None else []).append(
            f"{where}: parameter {var} of the component it replaces is not a variable of "
            f"{entry.label}; dropped")
        params = {k: v for k, v in params.items() if k != var}
    _set_parameters(entry, dict(params), f"{where}.parameters")
    return entry


def _local(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _has(entry, var: str) -> bool:
    from cosim.subsystem import Subsystem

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
    from cosim.subsystem import Subsystem

    if isinstance(member, Subsystem):
        return _inner_end(member, rest)
    return [(member.name, rest)] if _has(member, rest) else None


def _set_parameters(entry, params: dict, where: str) -> None:
    """A component keeps its parameters; a subsystem's go to the real components they name
    ('ctrl.k': its component ctrl's k; 'R': what its input connector R feeds)."""
    from cosim.subsystem import Subsystem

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
    from cosim.subsystem import Subsystem

    for m in sub.members.values():
        if m.name == name:
            return m
        if isinstance(m, Subsystem) and name.startswith(m.name + "."):
            return _real_member(m, name)
    raise KeyError(name)


def _subsystem_entry(name: str, spec: dict, path: Path, where: str, depth: int, units=(),
                     import_python: bool = True):
    from functools import partial

    from cosim.subsystem import load_subsystem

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
    from cosim.varmap import apply_map, check_map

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


_LIST_EXAMPLES = {"connections": "['sensor.R -> esc.R']", "seeds": "[sensor.seed]",
                  "order": "[sensor, ei, esc]"}


def _list_of_str(doc: dict, key: str, path: Path) -> list[str]:
    value = doc.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{path}: '{key}' must be a list of strings, like "
                          f"{_LIST_EXAMPLES[key]}")
    return value


def connection_list(doc: dict, where, example: str = "'a.out -> b.in'") -> list:
    """The connections of a system or subsystem file: strings, or one-key mappings of a string
    to its transformation."""
    value = doc.get("connections") or []
    if not isinstance(value, list) or not all(
            isinstance(v, str) or (isinstance(v, dict) and len(v) == 1) for v in value):
        raise ConfigError(f"{where}: 'connections' must be a list of {example} (each "
                          "optionally a key of {factor: F, offset: O, convert: false, "
                          "delay: 1})")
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
    """Every connection of a flat system: both ends exist, output to input, same type and
    unit; parameters, seeds and the order name what exists."""
    from cosim.transforms import report

    notes: list[str] = []
    flagged = check_links(str(system.path), system.members, system.links, notes,
                          system.unchecked)
    report(system, flagged, notes)
    check_values(system)


def check_links(where: str, instances: dict, links: list[Connection], notes: list[str],
                unchecked: list[str] | None = None) -> list[tuple[Connection, str]]:
    """Each connection between ``instances`` (name -> a component, subsystem or a subsystem's
    own connectors, ''): both ends exist, output to input, a connectable type, units one
    conversion joins (each conversion a line in ``notes``), an input fed once. Returns
    (connection, 'unchecked' or 'unknown') for those whose units cannot be checked
    (``cosim.transforms.warn``)."""
    fed: dict[tuple[str, str], object] = {}
    flagged: list[tuple[Connection, str]] = []
    for conn in links:
        w = f"{where}: connection '{conn}'"
        src_end, dst_end = _end(conn.src, conn.src_var), _end(conn.dst, conn.dst_var)
        if (conn.dst, conn.dst_var) in fed:
            raise ConfigError(f"{w}: {dst_end} is already fed by "
                              f"'{fed[(conn.dst, conn.dst_var)]}'; an input takes one source")
        fed[(conn.dst, conn.dst_var)] = conn
        a_inst, b_inst = _member(instances, conn.src, w), _member(instances, conn.dst, w)
        hidden = [n for n, m in ((conn.src, a_inst), (conn.dst, b_inst))
                  if not getattr(m, "imported", True)]
        if hidden:
            if unchecked is not None:
                unchecked.append(f"connection '{conn}' ({hidden[0]} not imported)")
            continue
        src, dst = a_inst.variable(conn.src_var, w), b_inst.variable(conn.dst_var, w)
        if src.causality != "output":
            raise ConfigError(f"{w}: {src_end} is {_a(src.causality)}, not an "
                              "output; connections run from an output to an input")
        if dst.causality != "input":
            raise ConfigError(f"{w}: {dst_end} is {_a(dst.causality)}, not an "
                              "input; connections run from an output to an input")
        a, b = a_inst.fmi_of(conn.src_var), b_inst.fmi_of(conn.dst_var)
        if not connectable(src.type, dst.type, a, b):
            note = ("an FMI 3 Enumeration holds 64 bits, an FMI 2 one 32" if "Enumeration" in
                    (src.type, dst.type) and a != b else "an FMI 2 Real connects to an FMI 3 "
                    "Float64, an Integer to an Int32")
            raise ConfigError(f"{w}: type mismatch, {src.type} -> {dst.type} ({note})")
        flag = _check_units(conn, (src, a_inst.model), (dst, b_inst.model), w, notes)
        if flag:
            flagged.append((conn, flag))
    return flagged


def _member(instances: dict, name: str, where: str):
    if name not in instances:
        raise ConfigError(f"{where}: unknown component {brief(name)}"
                          + suggest(name, [n for n in instances if n], "components"))
    return instances[name]


def check_values(system: SystemSpec) -> None:
    """Parameters, seeds and the order name what exists (and the values fit)."""
    where = str(system.path)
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
    seen: dict[str, str] = {}
    for c in system.components.values():
        cs = getattr(c.model, "coSimulation", None)
        if not getattr(cs, "canBeInstantiatedOnlyOncePerProcess", False):
            continue
        box = c.kind.reference(c)
        if box in seen:
            raise ConfigError(f"{system.path}: components {seen[box]} and {c.name} are both "
                              f"{c.label}, which can be instantiated only once per process "
                              "(its modelDescription says so); give each its own FMU")
        seen[box] = c.name


def _check_units(conn: Connection, src_end: tuple, dst_end: tuple, w: str,
                 notes: list[str]) -> str | None:
    """Refuses units no conversion joins and a transformation of the wrong type
    (``cosim.transforms``); a conversion goes into ``notes``. Returns 'unchecked' or 'unknown'
    for a connection whose units the master cannot check. Each end is (variable, the model
    that defines its units)."""
    from cosim.transforms import check

    flag, note = check(conn, src_end, dst_end, w)
    if note:
        notes.append(note)
    return flag


def slot_of(system: SystemSpec, c: ComponentSpec) -> str | None:
    """The slot a component fills: its own ``slot:``, else the slot of its name, if any."""
    if c.slot is not None:
        return c.slot
    return c.name if system.contracts and c.name in system.contracts else None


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
    """Gauss-Seidel order: dependency order of the connections, the delayed ones left out; a
    cycle is cut before its component listed first. An explicit ``order`` wins
    (``cosim.cycles``)."""
    return cycles.step_order(list(system.components), system.connections, system.order)
