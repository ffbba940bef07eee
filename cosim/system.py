"""System files: components (FMU and parameters) and connections, checked before anything runs.

A system file is YAML data::

    components:
      sensor: {fmu: ../build/fmus/LidarSensor.fmu, parameters: {od: 0.0}}
      ...
    connections:
      - sensor.R -> esc.R
    seeds: [sensor.seed]        # parameters that receive the scenario's seed

FMU paths are relative to the system file.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from cosim.errors import ConfigError, brief, suggest
from cosim.fmitypes import INT_RANGE, connectable, kind, unsupported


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
    fmu: Path
    parameters: dict = field(default_factory=dict)
    model: object = None  # fmpy ModelDescription, read during validation

    def variable(self, var: str, where: str):
        variables = {v.name: v for v in self.model.modelVariables}
        if var not in variables:
            raise ConfigError(f"{where}: {self.name} ({self.fmu.name}) has no variable {brief(var)}"
                              + suggest(var, variables, "variables"))
        why = unsupported(variables[var])
        if why:
            raise ConfigError(f"{where}: {self.name}.{var} ({self.fmu.name}) is {why}, which "
                              "the master does not exchange")
        return variables[var]


@dataclass
class SystemSpec:
    path: Path
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    seeds: list[tuple[str, str]]
    order: list[str] | None = None


MAX_YAML_BYTES = 10 * 1024 * 1024  # no scenario, system or sweep file is anywhere near this
MAX_YAML_NODES = 200_000  # nodes after alias expansion: an alias bomb is refused, not built
# YAML 1.2's floats (1e-2, 1.0e9, .5): PyYAML's 1.1 resolver reads 1e-2 as a string.
_FLOAT_1_2 = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$"
                        r"|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$")


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, duplicate keys refused and alias expansion bounded."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        own = [k for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge"]
        self.flatten_mapping(node)  # merge keys (<<) may be overridden: only own keys count
        for key_node in own:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: duplicate key "
                                  f"{key!r} (first at line {seen[key] + 1})")
            if isinstance(key, str | int | float | bool):
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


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


def load_yaml(path: Path) -> dict:
    try:
        if path.is_file() and path.stat().st_size > MAX_YAML_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_YAML_BYTES // 2**20} MB; a scenario, "
                              "system or sweep file is a few kB")
        if path.exists() and not path.is_file():
            raise ConfigError(f"{path}: not a regular file")
        doc = _safe_load(path.read_text(encoding="utf-8"))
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

    if not path.is_file():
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
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"{where}: {path} has an invalid modelDescription.xml: {first}") from None
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        lacks = ", without co-simulation" if md.fmiVersion in ("2.0", "3.0") else ""
        raise ConfigError(f"{where}: {path} is not an FMI 2.0 or 3.0 co-simulation FMU (it is "
                          f"FMI {md.fmiVersion}{lacks})")
    return md


def load_system(path: str | Path) -> SystemSpec:
    path = Path(path)
    doc = load_yaml(path)
    check_keys(doc, {"components", "connections", "seeds", "order"}, str(path))
    comps = doc.get("components") or {}
    if not isinstance(comps, dict) or not comps:
        raise ConfigError(f"{path}: 'components' must map instance names to {{fmu: ...}}")
    components = {}
    for name, spec in comps.items():
        where = f"{path}: components.{name}"
        if not isinstance(spec, dict) or "fmu" not in spec:
            raise ConfigError(f"{where}: needs an 'fmu' path")
        check_keys(spec, {"fmu", "parameters"}, where)
        if not isinstance(spec["fmu"], str) or not spec["fmu"]:
            raise ConfigError(f"{where}.fmu: must be the FMU's path, relative to this file")
        params = spec.get("parameters") or {}
        if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
            raise ConfigError(f"{where}.parameters: must map variable names to values, "
                              "like {od: 0.6}")
        fmu = (path.parent / spec["fmu"]).resolve()
        c = ComponentSpec(str(name), fmu, dict(params))
        c.model = read_fmu(fmu, where)
        components[c.name] = c
    lists = {key: _list_of_str(doc, key, path) for key in ("connections", "seeds", "order")}
    connections = [parse_connection(t, f"{path}: connections[{i}]")
                   for i, t in enumerate(lists["connections"])]
    seeds = [split_ref(s, f"{path}: seeds") for s in lists["seeds"]]
    system = SystemSpec(path, components, connections, seeds, lists["order"] or None)
    validate_system(system)
    return system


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
    for conn in system.connections:
        w = f"{where}: connection '{conn}'"
        if (conn.dst, conn.dst_var) in fed:
            raise ConfigError(f"{w}: {conn.dst}.{conn.dst_var} is already fed by "
                              f"'{fed[(conn.dst, conn.dst_var)]}'; an input takes one source")
        fed[(conn.dst, conn.dst_var)] = conn
        src = component(system, conn.src, w).variable(conn.src_var, w)
        dst = component(system, conn.dst, w).variable(conn.dst_var, w)
        if src.causality != "output":
            raise ConfigError(f"{w}: {conn.src}.{conn.src_var} is {_a(src.causality)}, not an "
                              "output; connections run from an output to an input")
        if dst.causality != "input":
            raise ConfigError(f"{w}: {conn.dst}.{conn.dst_var} is {_a(dst.causality)}, not an "
                              "input; connections run from an output to an input")
        if not connectable(src.type, dst.type):
            raise ConfigError(f"{w}: type mismatch, {src.type} -> {dst.type} (an FMI 2 Real "
                              "connects to an FMI 3 Float64, an Integer to an Int32)")
    for c in system.components.values():
        for var, value in c.parameters.items():
            check_settable(c, var, value, f"{where}: components.{c.name}.parameters", initial=True)
    for comp, var in system.seeds:
        check_settable(component(system, comp, f"{where}: seeds"), var, 0, f"{where}: seeds",
                       initial=True)
    if system.order:
        for name in system.order:
            component(system, name, f"{where}: order")


def check_settable(c: ComponentSpec, var: str, value, where: str, initial: bool) -> None:
    """A value may go to a parameter or input; mid-run only to tunable ones and inputs."""
    v = c.variable(var, where)
    if v.causality not in ("parameter", "input"):
        raise ConfigError(f"{where}: {c.name}.{var} is {_a(v.causality)}; only parameters and "
                          "inputs can be set")
    if not initial and v.causality == "parameter" and v.variability != "tunable":
        raise ConfigError(f"{where}: {c.name}.{var} is a {v.variability} parameter; it can only "
                          "be set before the run (put it under parameters)")
    coerce(v, value, f"{where}: {c.name}.{var}")




def _bound(v, side: str):
    """The variable's declared min or max (its own, else its declared type's), or None."""
    text = getattr(v, side, None)
    if text is None and getattr(v, "declaredType", None) is not None:
        text = getattr(v.declaredType, side, None)
    try:
        return None if text is None else float(text)
    except ValueError:
        return None


def coerce(v, value, where: str):
    """Convert a YAML or command-line value to the variable's FMI type, and check it against
    the type's domain (finite Reals, 32-bit Integers) and the declared min and max."""
    try:
        if kind(v.type) == "Real":
            if isinstance(value, bool):
                raise ValueError
            number = float(value)
        elif kind(v.type) == "Integer":
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            number = int(value)
        elif kind(v.type) == "Boolean":
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.lower() in ("true", "1")
            return bool(value)
        else:
            return str(value)
    except (TypeError, ValueError, OverflowError):
        shown = str(value) if len(str(value)) <= 40 else str(value)[:40] + "..."
        raise ConfigError(f"{where}: {shown!r} is not a valid {v.type}") from None
    if isinstance(number, float) and not math.isfinite(number):
        raise ConfigError(f"{where}: {number!r} is not a finite Real")
    lo_int, hi_int = INT_RANGE.get(v.type, INT_RANGE["Integer"])
    if isinstance(number, int) and not lo_int <= number <= hi_int:
        what = "an FMI Integer (32 bits, " if v.type == "Integer" else f"an FMI {v.type} ("
        raise ConfigError(f"{where}: {number} does not fit {what}{lo_int} to {hi_int})")
    lo, hi = _bound(v, "min"), _bound(v, "max")
    if (lo is not None and number < lo) or (hi is not None and number > hi):
        allowed = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ConfigError(f"{where}: {number:g} is outside the declared range {allowed} of "
                          f"{v.name}")
    return number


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
