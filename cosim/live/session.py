"""A live session as a scenario: the one that was run, plus every change made on the page as an
event at the time of the step it took effect at.

Running that scenario (``lidar-esc run session.yaml``) reproduces the live run's results.csv
byte for byte: an event at t applies before the first step at t_k >= t
(``cosim.manipulators.due``), the page's changes were applied before the step at exactly their
t, and the scenario's own events at the same t come first in both (they are listed first, and
the scenario loader's sort by time is stable).

What the replay needs besides the scenario's own keys is data in the document, under
``session`` (``cosim.scenario`` reads it): the algorithm, the swapped components, the
scenario file it came from, and the sha256 of every file the run read (the system file and
its bases, each component's FMU or ``python:`` source files, the input file). A replay checks
those digests before it loads an FMU or imports a module, so a file edited since the session
is named instead of giving other results. The comment at the top holds numbers only: no name
from outside is written where YAML would not escape it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from cosim import options as run_options
from cosim import safefs
from cosim.clock import Clock
from cosim.errors import ConfigError

if TYPE_CHECKING:  # a type only: cosim.scenario imports this module to check a session
    from cosim.scenario import Scenario

FILE = "session.yaml"
KEYS = {"scenario", "algorithm", "swaps", "digests"}


def digests(scenario: Scenario) -> dict:
    """The sha256 of every file the run reads: the system file and its bases, each
    component's code (``cosim.digests``: the FMU, or a python: component's
    source files) and the input file."""
    from cosim.digests import sha256_file

    out = {"system": {str(p): sha256_file(p) for p in system_files(scenario.system.path)},
           "components": {n: c.kind.digest(c)
                          for n, c in scenario.system.components.items()}}
    if scenario.inputs is not None:
        out["inputs"] = sha256_file(scenario.inputs.path)
    return out


def system_files(path: str | Path) -> list[Path]:
    """A system file and the bases it derives from (an SSP: the archive alone)."""
    from cosim.bases import MAX_BASES
    from cosim.yamlfile import load_yaml

    files = [Path(path).resolve()]
    while files[-1].suffix.lower() != ".ssp" and len(files) <= MAX_BASES:
        base = load_yaml(files[-1]).get("base")
        if not isinstance(base, str) or not base:
            break
        files.append((files[-1].parent / base).resolve())
    return files


def document(scenario: Scenario, events: list[tuple[float, dict]],
             stopped_at: float | None = None, session: dict | None = None) -> dict:
    """The scenario as it ran (every option and ``--set`` applied, files as absolute paths),
    the page's changes appended to its events and, for a run stopped early, that time as its
    end (if the components' own steps divide the shorter run; else the scenario's end stays,
    and the replay's first rows are the session's). ``session``: the ``session`` key
    (algorithm, swaps, digests; the scenario's path is added)."""
    s = scenario
    clock = Clock(s.start_time, s.step)
    doc = {"description": s.doc.get("description"), "system": str(Path(s.system.path).resolve()),
           "start_time": s.start_time, "step": s.step,
           "steps": {name: clock.span(m) for name, m in s.steps.items()},
           "parameters": {f"{c}.{v}": x for (c, v), x in s.parameters.items()},
           "events": [*({"t": e.t, "set": {f"{c}.{v}": x for (c, v), x in e.values.items()}}
                        for e in s.events),
                      *({"t": t, "set": dict(values)} for t, values in events)],
           **run_options.recorded(s), "metrics": s.metrics,
           "session": {"scenario": str(Path(s.path).resolve()), **(session or {})}}
    if stopped_at is not None and stopped_at > s.start_time and _divides(s, stopped_at):
        doc["stop_time"] = stopped_at
    return {k: v for k, v in doc.items() if v is not None and v != {}}


def _divides(scenario: Scenario, stop: float) -> bool:
    n = Clock(scenario.start_time, scenario.step).index(stop)
    return n.denominator == 1 and all(n % m == 0 for m in scenario.steps.values())


def text(scenario: Scenario, events: list[tuple[float, dict]], session: dict | None = None,
         stopped_at: float | None = None) -> str:
    doc = document(scenario, events, stopped_at, session)
    header = ["# A live session: the scenario as it ran, plus each change made on the page as",
              "# an event at the time of the step it took effect at.",
              f"# {len(events)} change(s)"
              + (f"; stopped at t={stopped_at:g} s" if stopped_at is not None else "")
              + ". Running this file reproduces the session's results.csv."]
    body = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    return "\n".join(header) + "\n" + body


def write(out: Path, scenario: Scenario, events: list[tuple[float, dict]],
          session: dict | None = None, stopped_at: float | None = None) -> None:
    """Write (atomically) ``out/session.yaml``, the folder's run being this one: in the folder
    opened without following a link, as the run's own files are (and listed in run.json)."""
    from cosim import outdir

    with safefs.Folder.open(out) as folder:
        outdir.created(folder, FILE)
        folder.write_atomic(FILE, text(scenario, events, session, stopped_at))


def recorded(doc: dict, where: str) -> dict:
    """A scenario's ``session`` key, checked: {algorithm, swaps, digests, scenario}."""
    from cosim.algorithms import ALGORITHMS
    from cosim.yamlfile import check_keys

    session = doc["session"]
    if not isinstance(session, dict):
        raise ConfigError(f"{where}: 'session' must be a mapping (algorithm, swaps, digests)")
    check_keys(session, KEYS, f"{where}: session")
    algorithm = session.get("algorithm")
    if algorithm is not None and algorithm not in ALGORITHMS:
        raise ConfigError(f"{where}: session.algorithm {str(algorithm)[:40]!r}: choose one of "
                          f"{', '.join(ALGORITHMS)}")
    swaps = session.get("swaps") or {}
    if not isinstance(swaps, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                              for k, v in swaps.items()):
        raise ConfigError(f"{where}: session.swaps must map instance names to an FMU path or "
                          "'python:module:Class'")
    digest_doc = session.get("digests")
    if digest_doc is not None and not isinstance(digest_doc, dict):
        raise ConfigError(f"{where}: session.digests must be a mapping")
    return {**session, "swaps": swaps}


def check_digests(session: dict, system_path: Path | None, swaps: dict, replaced: set[str],
                  inputs: Path | None, where: str) -> None:
    """The files a replay would read still have the session's digests: checked before any
    FMU is loaded or module imported (the system is read without importing), so an edited
    file is named instead of giving other results. ``system_path`` None: the command line
    named another system; ``replaced``: the components its swaps replace (neither is
    checked)."""
    from cosim.digests import sha256_file
    from cosim.system import load_system

    recorded_ = session.get("digests")
    if recorded_ is None:
        return
    fix = ("replay it on the files it ran, or delete session.digests to run it on these "
           "files as they are now")
    systems = recorded_.get("system") or {}
    if system_path is not None:
        now = [str(p) for p in system_files(system_path)]
        if not isinstance(systems, dict) or list(systems) != now:
            raise ConfigError(f"{where}: session.digests.system names other system files than "
                              f"{now[0]} and its bases; {fix}")
        for name, digest in systems.items():
            if _sha_or_none(name, sha256_file) != digest:
                raise ConfigError(f"{where}: session.digests: the system file {name} changed "
                                  f"since the session; {fix}")
        # (an SSP holds its FMUs: the archive's digest covers them)
        system = None if system_path.suffix.lower() == ".ssp" else load_system(
            system_path, swaps, check_contracts=False, import_python=False)
        wanted = recorded_.get("components") or {}
        for name, c in (system.components if system else {}).items():
            if name in replaced:
                continue
            try:
                digest = c.kind.digest(c)
            except (OSError, ConfigError):
                digest = None
            if not isinstance(wanted, dict) or wanted.get(name) != digest:
                raise ConfigError(f"{where}: session.digests: component {name}'s code "
                                  f"({c.label}) changed since the session; {fix}")
    if inputs is not None and "inputs" in recorded_ and \
            _sha_or_none(inputs, sha256_file) != recorded_["inputs"]:
        raise ConfigError(f"{where}: session.digests: the input file {inputs} changed since "
                          f"the session; {fix}")


def _sha_or_none(path, sha) -> str | None:
    try:
        return sha(path)
    except OSError:
        return None

