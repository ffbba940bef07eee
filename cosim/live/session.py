"""A live session as a scenario: the one that was run, plus every change made on the page as an
event at the time of the step it took effect at.

Running that scenario with the same algorithm and swaps (``replay_flags``) reproduces the live
run's results.csv byte for byte: an event at t applies before the first step at t_k >= t
(``cosim.manipulators.due``), the page's changes were applied before the step at exactly their
t, and the scenario's own events at the same t come first in both (they are listed first, and
the scenario loader's sort by time is stable).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from cosim import safefs
from cosim.scenario import Scenario

FILE = "session.yaml"


def document(scenario: Scenario, events: list[tuple[float, dict]],
             stopped_at: float | None = None) -> dict:
    """The scenario as it ran (every option and ``--set`` applied, files as absolute paths),
    the page's changes appended to its events and, for a run stopped early, that time as its
    end (if the components' own steps divide the shorter run; else the scenario's end stays,
    and the replay's first rows are the session's)."""
    s = scenario
    doc = {"description": s.doc.get("description"), "system": str(Path(s.system.path).resolve()),
           "start_time": s.start_time, "stop_time": s.stop_time, "step": s.step,
           "steps": {name: m * s.step for name, m in s.steps.items()},
           "parameters": {f"{c}.{v}": x for (c, v), x in s.parameters.items()},
           "events": [*({"t": e.t, "set": {f"{c}.{v}": x for (c, v), x in e.values.items()}}
                        for e in s.events),
                      *({"t": t, "set": dict(values)} for t, values in events)],
           "record": [f"{c}.{v}" for c, v in s.record],
           "output_interval": s.output_interval,
           "inputs": None if s.inputs is None else str(Path(s.inputs.path).resolve()),
           "relative_tolerance": s.relative_tolerance, "seed": s.seed, "metrics": s.metrics}
    if stopped_at is not None and stopped_at > s.start_time and _divides(s, stopped_at):
        doc["stop_time"] = stopped_at
    return {k: v for k, v in doc.items() if v is not None and v != {}}


def _divides(scenario: Scenario, stop: float) -> bool:
    n = round((stop - scenario.start_time) / scenario.step)
    return all(n % m == 0 for m in scenario.steps.values())


def replay_flags(algorithm: str, swaps: dict[str, str] | None = None) -> str:
    """The options of ``run`` that a replay needs besides the file (a scenario file names
    neither the algorithm nor swapped components)."""
    flags = [] if algorithm == "gauss-seidel" else [f"--algorithm {algorithm}"]
    return " ".join(flags + [f"--swap {k}={v}" for k, v in (swaps or {}).items()])


def text(scenario: Scenario, events: list[tuple[float, dict]], flags: str,
         stopped_at: float | None = None) -> str:
    doc = document(scenario, events, stopped_at)
    header = [f"# A live session of {scenario.path}: the scenario as it ran, plus each change",
              "# made on the page as an event at the time of the step it took effect at.",
              f"# {len(events)} change(s)"
              + (f"; stopped at t={stopped_at:g} s" if stopped_at is not None else "")
              + ". Running this file reproduces the session's results.csv"
              + (f" with {flags}." if flags else ".")]
    body = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    return "\n".join(header) + "\n" + body


def write(out: Path, scenario: Scenario, events: list[tuple[float, dict]], flags: str,
          stopped_at: float | None = None) -> None:
    """Write (atomically) ``out/session.yaml``, the folder's run being this one: in the folder
    opened without following a link, as the run's own files are."""
    with safefs.Folder.open(out) as folder:
        folder.write_atomic(FILE, text(scenario, events, flags, stopped_at))
