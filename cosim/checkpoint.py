"""Checkpoint files: versioned JSON data, validated before anything in them is used.

Format 1 (``checkpoint.json``)::

    {"format": 1, "k_next": int, "rows": int, "n_steps": int, "t_next": float,
     "columns": [str], "fingerprint": {"scenario": sha256, "system": sha256,
                                       "resolved": sha256, "fmus": {instance: sha256}},
     "files": {"results.csv": {"rows": int, "sha256": str}},
     "outputs": {instance: {variable: number | bool | str}},
     "pending": {instance: {variable: ...}}, "manipulators": [json],
     "fmu_states": {instance: base64 of the FMU's fmi2SerializeFMUstate bytes},
     "sha256": digest of all the above (canonical JSON, sorted keys)}

The fingerprint ties a checkpoint to the scenario, system and FMU files it was written for,
the results digest to the rows before it, and the body digest catches any edit that does not
recompute it. A checkpoint is data: nothing in it names code
(the FMUs' own states are versioned JSON too), so an edited one can at worst be refused.
Digests catch a changed input and an inconsistent edit; a forgery that recomputes every digest
is not detectable without a secret, and is not the threat this guards against.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import math
from pathlib import Path

from cosim.errors import ConfigError
from cosim.fmitypes import INT_RANGE, kind

FORMAT = 1
MAX_BYTES = 512 * 1024 * 1024  # far above any real checkpoint (the loop's is about 60 kB)
RUN_KEYS = {"scenario": str, "sets": list, "seed": (int, type(None)),
            "stop_time": (int, float, type(None)), "algorithm": str,
            "checkpoint_every": (int, float, type(None)), "plot": bool}
# Keys a run.json of an older version may lack, with the value they then have.
OPTIONAL_RUN_KEYS = {"system": ((str, type(None)), None), "swaps": (dict, {}),
                     "start_values": (dict, {}), "options": (dict, {})}


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint(scenario, resolved: dict) -> dict:
    """Digests of what a run depends on: its files and its resolved settings. The settings'
    file paths are left out (the files' own digests cover them, and a path may be relative or
    a temporary extraction)."""
    settings = {k: v for k, v in resolved.items() if k not in ("file", "system", "components")}
    settings["components"] = {n: c.get("parameters") for n, c in
                              resolved.get("components", {}).items()}
    doc = {"scenario": sha256_file(scenario.path), "system": sha256_file(scenario.system.path),
           "resolved": hashlib.sha256(json.dumps(settings, sort_keys=True).encode())
           .hexdigest(),
           "fmus": {n: _component_digest(c) for n, c in scenario.system.components.items()}}
    if getattr(scenario, "inputs", None) is not None:
        doc["inputs"] = sha256_file(scenario.inputs.path)
    return doc


def _component_digest(c) -> str | None:
    """An FMU's file, or every source file a python: component's module imports."""
    if c.fmu is not None:
        return sha256_file(c.fmu)
    if c.source is None:
        return None
    from cosim.python_component import source_files

    h = hashlib.sha256()
    for path in source_files(c.source):
        h.update(path.name.encode() + b"\0" + sha256_file(path).encode())
    return h.hexdigest()


def read_json(path: Path, what: str, fix: str) -> dict:
    """A bounded JSON object from ``path``; one line naming the file otherwise."""
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise ConfigError(f"{path}: {size} bytes, above the {MAX_BYTES} a {what} may hold; "
                              f"{fix}")
        doc = json.loads(path.read_bytes().decode("utf-8"), object_pairs_hook=_unique)
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a {what}; {fix}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8, so not a {what}; {fix}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not a readable {what} (line {exc.lineno}: {exc.msg}, "
                          f"truncated or edited); {fix}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a {what} is a JSON object, got {type(doc).__name__}; {fix}")
    return doc


def _unique(pairs: list) -> dict:
    keys = [k for k, _ in pairs]
    if len(set(keys)) != len(keys):
        raise json.JSONDecodeError(f"duplicate key {next(k for k in keys if keys.count(k) > 1)!r}"
                                   [:80], "", 0)
    return dict(pairs)


def check_invocation(doc: dict, path: Path) -> dict:
    """run.json: the keys a resume reads, with their types."""
    for key, expected in RUN_KEYS.items():
        if key not in doc:
            raise ConfigError(f"{path}: '{key}' is missing; this is not a run's run.json")
        value = doc[key]
        if not isinstance(value, expected) or (isinstance(value, bool) and expected is not bool):
            raise ConfigError(f"{path}: '{key}' has the wrong type ({type(value).__name__}); "
                              "the file was edited; run the scenario again")
    if not all(isinstance(s, str) for s in doc["sets"]):
        raise ConfigError(f"{path}: 'sets' must be a list of INSTANCE.VARIABLE=VALUE strings")
    for key, (expected, default) in OPTIONAL_RUN_KEYS.items():
        doc.setdefault(key, default)
        if not isinstance(doc[key], expected):
            raise ConfigError(f"{path}: '{key}' has the wrong type ({type(doc[key]).__name__})"
                              "; the file was edited; run the scenario again")
    if set(doc["options"]) - {"record", "output_interval", "input_file", "relative_tolerance"}:
        raise ConfigError(f"{path}: 'options' holds an unknown key; the file was edited")
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in doc["swaps"].items()):
        raise ConfigError(f"{path}: 'swaps' must map instance names to FMU paths or "
                          "python:module:Class")
    every = doc["checkpoint_every"]
    if every is not None and not (math.isfinite(every) and every > 0):
        raise ConfigError(f"{path}: 'checkpoint_every' must be positive, got {every!r}")
    from cosim.algorithms import ALGORITHMS

    if doc["algorithm"] not in ALGORITHMS:
        raise ConfigError(f"{path}: 'algorithm' {doc['algorithm'][:40]!r} is not one of "
                          f"{', '.join(ALGORITHMS)}")
    return doc


def misfit(path: Path, what: str) -> ConfigError:
    return ConfigError(f"{path}: {what}; it cannot continue this run (run it again, with "
                       "--overwrite)")


def _int(doc: dict, key: str, path: Path) -> int:
    value = doc.get(key)
    if not isinstance(value, int) or isinstance(value, bool):
        raise misfit(path, f"'{key}' must be an integer, got {type(value).__name__}")
    return value


def body_digest(doc: dict) -> str:
    """sha256 of everything in the checkpoint but this digest (canonical JSON)."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def check(doc: dict, path: Path, *, n_steps: int, t0: float, h: float, columns: list[str],
          fingerprint_now: dict, components: list[str], output_every: int = 1) -> None:
    """The checkpoint's schema and its fit to the run about to continue."""
    if doc.get("format") != FORMAT:
        raise misfit(path, f"format {doc.get('format')!r}, this version reads format {FORMAT} "
                    "(written by another version, or edited)")
    if doc.get("sha256") != body_digest(doc):
        raise misfit(path, "its contents do not match its sha256 (edited or damaged)")
    for key, expected in (("columns", list), ("fingerprint", dict), ("files", dict),
                          ("outputs", dict), ("pending", dict), ("manipulators", list),
                          ("fmu_states", dict)):
        if not isinstance(doc.get(key), expected):
            raise misfit(path, f"'{key}' must be a JSON {expected.__name__}")
    if _int(doc, "n_steps", path) != n_steps:
        raise misfit(path, f"it was written for {doc['n_steps']} steps, the scenario now has "
                    f"{n_steps}")
    k_next = _int(doc, "k_next", path)
    if not 1 <= k_next < n_steps:
        raise misfit(path, f"step index k_next={k_next} is outside 1 to {n_steps - 1}")
    if _int(doc, "rows", path) != k_next // output_every + 1:
        raise misfit(path, f"rows={doc['rows']} does not fit k_next={k_next} (a row every "
                    f"{output_every} step(s), plus t0)")
    t_next = doc.get("t_next")
    if not isinstance(t_next, float) or not math.isclose(t_next, t0 + k_next * h,
                                                         rel_tol=0, abs_tol=1e-9):
        raise misfit(path, f"t_next={t_next!r} is not step {k_next}'s time {t0 + k_next * h:g}")
    if doc["columns"] != columns:
        raise misfit(path, "its recorded columns differ from the scenario's")
    changed = _changed(doc["fingerprint"], fingerprint_now)
    if changed:
        raise misfit(path, f"{changed} changed since it was written")
    if sorted(doc["fmu_states"]) != sorted(components):
        raise misfit(path, f"it holds states for {sorted(doc['fmu_states'])}, the system has "
                    f"{sorted(components)}")


def _changed(then: dict, now: dict) -> str | None:
    for key in ("scenario", "system", "resolved"):
        if then.get(key) != now[key]:
            return {"scenario": "the scenario file", "system": "the system file",
                    "resolved": "the run's settings (run.json)"}[key]
    fmus = then.get("fmus")
    if not isinstance(fmus, dict) or sorted(fmus) != sorted(now["fmus"]):
        return "the system's components"
    for name, digest in now["fmus"].items():
        if fmus[name] != digest:
            return f"component {name}'s FMU"
    return None


def fmu_state(doc: dict, name: str, path: Path) -> bytes:
    blob = doc["fmu_states"][name]
    if not isinstance(blob, str):
        raise misfit(path, f"component {name}'s state must be a base64 string")
    try:
        return base64.b64decode(blob, validate=True)
    except (binascii.Error, ValueError):
        raise misfit(path, f"component {name}'s state is not valid base64") from None


def check_values(saved: object, kinds: dict[str, dict[str, str]], key: str, path: Path,
                 subset: bool = False) -> None:
    """``outputs`` or ``pending``: the wiring's instances and variables (``kinds``: their FMI
    types), each value finite and of its type."""
    if not isinstance(saved, dict):
        raise misfit(path, f"'{key}' must be a JSON object")
    if set(saved) - set(kinds) or (not subset and set(saved) != set(kinds)):
        raise misfit(path, f"'{key}' names instances {sorted(saved)}, the system's are "
                    f"{sorted(kinds)}")
    for name, values in saved.items():
        names = kinds[name]
        if not isinstance(values, dict) or set(values) != set(names):
            raise misfit(path, f"'{key}.{name}' does not hold exactly {name}'s outputs")
        for var, value in values.items():
            if not _fits(value, names[var]):
                raise misfit(path, f"'{key}.{name}.{var}' is {str(value)[:40]!r}, not a valid "
                            f"{names[var]}")


def _fits(value: object, fmi_type: str) -> bool:
    if kind(fmi_type) == "Boolean":  # FMI 2 Booleans are stored as 0/1, FMI 3 ones as bool
        return isinstance(value, bool) or (isinstance(value, int) and value in (0, 1))
    if isinstance(value, bool):
        return False
    if kind(fmi_type) == "Real":
        return isinstance(value, (int, float)) and math.isfinite(value)
    if kind(fmi_type) == "Integer":
        lo, hi = INT_RANGE.get(fmi_type, INT_RANGE["Integer"])
        return isinstance(value, int) and lo <= value <= hi
    return isinstance(value, str)
