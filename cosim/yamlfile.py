"""YAML files read safely (scenarios, systems, subsystems, sweeps, contracts, sessions): PyYAML's
SafeLoader with YAML 1.2 floats, duplicate keys refused and sizes bounded; and the checks of
what they hold: known keys, instance names, file names."""

from __future__ import annotations

import difflib
import re
from pathlib import Path

import yaml

from cosim.errors import ConfigError, brief, suggest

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
