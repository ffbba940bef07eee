"""Checkpoint files: versioned JSON data, sealed with this account's key, validated before
anything in them is used.

Format 3 (``checkpoint.json``; format 2's settings digest left the recorded variables out and
took a relative input file's path as given, so it is refused by its format, not as changed)::

    {"format": 3, "k_next": int, "rows": int, "n_steps": int, "t_next": float,
     "columns": [str], "fingerprint": {"scenario": sha256, "system": sha256,
                                       "resolved": sha256, "fmus": {instance: sha256},
                                       "inputs": sha256 (with an input file),
                                       "paths": {"scenario": str, "system": str,
                                                 "fmus": {instance: str or "python:REF"},
                                                 "sources": {instance: [str]},
                                                 "inputs": str},
                                       "invocation": {run.json's keys}},
     "files": {"results.csv": {"rows": int, "sha256": str}},
     "outputs": {instance: {variable: number | bool | str}},
     "pending": {instance: {variable: ...}}, "manipulators": [json],
     "fmu_states": {instance: base64 of the FMU's fmi2SerializeFMUstate bytes},
     "sha256": HMAC-SHA256 of all the above (canonical JSON, sorted keys)}

The seal is an HMAC keyed with a secret of this account (``cosim.seal``), so a checkpoint
that anyone else wrote or edited is refused before anything in it is used; resume takes what
to run only from the sealed record (``fingerprint.invocation`` and ``paths``) and checks every
file it names against its digest before an FMU is loaded or a python: component's module is
imported (``check_unchanged_code``; the digest of a python: component covers its module and
every module of the project it imports). The fingerprint ties a checkpoint
to those files, the results digest to the rows before it. A checkpoint is data: nothing in it
names code (the FMUs' own states are versioned JSON too).
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import hmac
import json
import math
from pathlib import Path

from cosim import options as run_options
from cosim.digests import sha256_file, sources_digest
from cosim.errors import ConfigError
from cosim.fmitypes import INT_RANGE, kind

FORMAT = 3
MAX_BYTES = 512 * 1024 * 1024  # far above any real checkpoint (the loop's is about 60 kB)
# run.json's own keys, with their types; the run options' come from cosim.options' table,
# each with the value of an option not given (which a run.json lacking it, an older one, has).
RUN_KEYS = {"scenario": str, "plot": bool}
OPTIONAL_RUN_KEYS = {"options": (dict, {}),
                     **{o.name: (o.json_types(), o.json_default())
                        for o in run_options.OPTIONS if not o.in_options}}


def key() -> bytes:
    """This account's sealing key (created on first use)."""
    from cosim.seal import key as account_key

    return account_key()


def fingerprint(scenario, resolved: dict, invocation: dict | None = None) -> dict:
    """Digests and paths of what a run depends on: its files and its resolved settings, and
    the invocation that runs it again. The settings' digest leaves file paths out (a path may
    be relative or a temporary extraction); ``paths`` records where the files were."""
    settings = {k: v for k, v in resolved.items() if k not in ("file", "system", "components")}
    settings["components"] = {n: c.get("parameters") for n, c in
                              resolved.get("components", {}).items()}
    comps = scenario.system.components
    doc = {"scenario": sha256_file(scenario.path), "system": sha256_file(scenario.system.path),
           "resolved": hashlib.sha256(json.dumps(settings, sort_keys=True).encode())
           .hexdigest(),
           "fmus": {n: c.kind.digest(c) for n, c in comps.items()},
           "paths": {"scenario": str(Path(scenario.path).resolve()),
                     "system": str(Path(scenario.system.path).resolve()),
                     "fmus": {n: c.kind.origin(c) for n, c in comps.items()},
                     "sources": {n: [str(p) for p in files] for n, c in comps.items()
                                 if (files := c.kind.sources(c)) is not None}},
           "invocation": {**{k: None for k in RUN_KEYS},
                          **{k: d for k, (_, d) in OPTIONAL_RUN_KEYS.items()},
                          **{k: v for k, v in (invocation or {}).items()
                             if k in RUN_KEYS or k in OPTIONAL_RUN_KEYS}}}
    subsystems = {n: sha256_file(sub.path) for n, sub in
                  getattr(scenario.system, "subsystems", {}).items()
                  if Path(sub.path).suffix.lower() != ".ssp"}  # an SSP's: its system file
    if subsystems:
        doc["subsystems"] = subsystems
    if getattr(scenario, "inputs", None) is not None:
        doc["inputs"] = sha256_file(scenario.inputs.path)
        doc["paths"]["inputs"] = str(Path(scenario.inputs.path).resolve())
    return doc


def check_unchanged_code(doc: dict, path: Path) -> None:
    """Before the scenario is loaded again (loading a system imports its python: classes), the
    scenario, system and python: source files the sealed record names still have its digests:
    a resume runs no code that the original run did not run."""
    record = doc.get("fingerprint")
    paths = record.get("paths") if isinstance(record, dict) else None
    if not isinstance(paths, dict) or not isinstance(paths.get("sources"), dict):
        raise misfit(path, "it records no file paths")
    for key in ("scenario", "system"):
        if not isinstance(paths.get(key), str) or _digest_or_none(paths[key]) != record.get(key):
            raise misfit(path, f"the {key} file {paths.get(key)} changed since it was written")
    fmus = record.get("fmus") if isinstance(record.get("fmus"), dict) else {}
    for name, files in paths["sources"].items():
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise misfit(path, f"component {name}'s source files must be a list of paths")
        try:
            digest = sources_digest([Path(f) for f in files])
        except OSError:
            digest = None
        if digest is None or digest != fmus.get(name):
            raise misfit(path, f"component {name}'s python: source files changed since it "
                         "was written")


def _digest_or_none(path: str) -> str | None:
    try:
        return sha256_file(path)
    except OSError:
        return None


def read_json(folder, name: str, what: str, fix: str) -> dict:
    """A bounded JSON object from the file ``name`` of ``folder`` (a ``cosim.safefs.Folder``,
    never through a link); one line naming the file otherwise."""
    path = folder.path / name
    try:
        data = folder.read_bytes(name, MAX_BYTES)
        doc = json.loads(data.decode("utf-8"), object_pairs_hook=_unique)
    except ConfigError:
        raise ConfigError(f"{path}: above the {MAX_BYTES} bytes a {what} may hold; {fix}"
                          ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror}); {fix}") from None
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
    """An invocation (the checkpoint's record of run.json): the keys a resume reads, with
    their types."""
    if not isinstance(doc, dict):
        raise misfit(path, "it records no invocation")
    for key, expected in RUN_KEYS.items():
        if key not in doc:
            raise ConfigError(f"{path}: '{key}' is missing; this is not a run's run.json")
        _check_type(doc, key, (expected,), path)
    for key, (expected, default) in OPTIONAL_RUN_KEYS.items():
        doc.setdefault(key, default)
        _check_type(doc, key, expected, path)
    nested = {o.name: o.json_types() for o in run_options.OPTIONS if o.in_options}
    if set(doc["options"]) - set(nested):
        raise ConfigError(f"{path}: 'options' holds an unknown key; the file was edited")
    for key in doc["options"]:
        _check_type(doc["options"], key, nested[key], path)
    if not all(isinstance(s, str) for s in doc["sets"]):
        raise ConfigError(f"{path}: 'sets' must be a list of INSTANCE.VARIABLE=VALUE strings")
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


def _check_type(doc: dict, key: str, expected: tuple, path: Path) -> None:
    value = doc[key]
    if not isinstance(value, expected) or (isinstance(value, bool) and bool not in expected):
        raise ConfigError(f"{path}: '{key}' has the wrong type ({type(value).__name__}); "
                          "the file was edited; run the scenario again")


def check_sealed(doc: dict, path: Path) -> dict:
    """The format and the seal, before anything else is read; returns the sealed invocation."""
    if doc.get("format") != FORMAT:
        raise misfit(path, f"format {str(doc.get('format'))[:20]!r}, this version reads format "
                     f"{FORMAT} (written by another version, or edited)")
    if doc.get("sha256") != body_digest(doc):
        raise misfit(path, "its contents do not match its sha256 seal, keyed with this "
                     "account's checkpoint key (edited, damaged, or written by someone else)")
    record = doc.get("fingerprint")
    return check_invocation(record.get("invocation") if isinstance(record, dict) else None,
                            path)


def same_invocation(on_disk: dict, sealed: dict, path: Path) -> None:
    """run.json must say what the sealed record says."""
    check_invocation(on_disk, path)
    changed = [k for k in (*RUN_KEYS, *OPTIONAL_RUN_KEYS) if on_disk.get(k) != sealed.get(k)]
    if changed:
        raise ConfigError(f"{path}: '{changed[0]}' differs from the run its sealed checkpoint "
                          "records (run.json was edited); resume runs only what the "
                          "checkpoint records; run the scenario again with overwrite=True")


def misfit(path: Path, what: str) -> ConfigError:
    return ConfigError(f"{path}: {what}; it cannot continue this run (run it again, with "
                       "overwrite=True)")


def _int(doc: dict, key: str, path: Path) -> int:
    value = doc.get(key)
    if not isinstance(value, int) or isinstance(value, bool):
        raise misfit(path, f"'{key}' must be an integer, got {type(value).__name__}")
    return value


def body_digest(doc: dict) -> str:
    """The seal: HMAC-SHA256, keyed with this account's key, of everything in the checkpoint
    but the seal itself (canonical JSON)."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    return hmac.new(key(), json.dumps(body, sort_keys=True).encode(), "sha256").hexdigest()


def check(doc: dict, path: Path, *, n_steps: int, t0: float, h: float, columns: list[str],
          fingerprint_now: dict, components: list[str], output_every: int = 1) -> None:
    """The checkpoint's schema and its fit to the run about to continue."""
    check_sealed(doc, path)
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
    if then.get("subsystems") != now.get("subsystems"):
        return "a subsystem file"
    fmus = then.get("fmus")
    if not isinstance(fmus, dict) or sorted(fmus) != sorted(now["fmus"]):
        return "the system's components"
    for name, digest in now["fmus"].items():
        if fmus[name] != digest:
            python = str(now.get("paths", {}).get("fmus", {}).get(name, "")).startswith("python:")
            return f"component {name}'s {'python: source files' if python else 'FMU'}"
    paths = then.get("paths") if isinstance(then.get("paths"), dict) else {}
    for key in ("scenario", "system"):
        if paths.get(key) != now["paths"][key]:
            return f"the {key} file's path (now {now['paths'][key]})"
    saved = paths.get("fmus") if isinstance(paths.get("fmus"), dict) else {}
    for name, where in now["paths"]["fmus"].items():
        if saved.get(name) != where:
            return f"component {name}'s FMU path (now {where})"
    if paths.get("sources") != now["paths"]["sources"]:
        return "the python: components' source files"
    if then.get("inputs") != now.get("inputs") or paths.get("inputs") != now["paths"].get(
            "inputs"):
        return "the input file"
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
