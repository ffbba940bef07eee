"""Scenario files: a system plus time, steps, parameters, events, recording and the seed.

::

    system: ../systems/loop.yaml     # relative to this file; or an SSP archive's system
    start_time: 0.0
    stop_time: 240.0
    step: 0.1                        # macro step (s)
    steps: {ei: 0.1}                 # per component, a multiple of the macro step dividing the run
    parameters: {sensor.od: 0.0}     # set before initialization
    events:                          # set at a time (tunable parameters and inputs)
      - {t: 60, set: {sensor.od: 0.6}}
    record: [sensor.R, esc.R_ref]    # default: every output
    output_interval: 1.0             # optional: a row every this many seconds (default: each step)
    inputs: signals.csv              # optional input signals (cosim.inputs), relative to this file
    relative_tolerance: 1e-6         # optional: for FMUs with their own solver (setupExperiment)
    seed: 1
    metrics: lidar-esc               # optional named metrics and plot plug-in
    session: {algorithm: jacobi, swaps: {...}, digests: {...}}   # a live session's replay
    # and the key of any other run option of cosim.options (README, "Run options")

Scenarios are data: loaded with ``yaml.safe_load``, never evaluated. A scenario runs the code
of the system it names (its FMUs and ``python:`` modules) when it is run, and no other.
``session`` (written by ``lidar-esc live``, ``cosim.live.session``) gives the algorithm and the
swaps the session ran with, and the digests of the files it read, checked before anything of
the system is loaded.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from cosim import options as run_options
from cosim.checks import check_settable
from cosim.clock import Clock
from cosim.entries import has_variable
from cosim.errors import ConfigError, SystemNote, brief
from cosim.names import default_record, ends, instance, locate, unimported
from cosim.options import check_horizon, check_steps
from cosim.specs import SystemSpec, component, slot_of
from cosim.system import load_system
from cosim.values import coerce
from cosim.yamlfile import check_keys, file_value, load_yaml

KEYS = {"system", "start_time", "step", "steps", "parameters", "events", "metrics",
        "description", "session", *(o.key for o in run_options.OF_SCENARIO)}
EVENT_KEYS = {"t", "set"}


@dataclass(frozen=True)
class Event:
    t: float
    values: dict[tuple[str, str], object]


@dataclass
class Scenario:
    path: Path
    system: SystemSpec
    start_time: float
    stop_time: float
    step: float
    steps: dict[str, int]  # component -> macro steps per component step
    parameters: dict[tuple[str, str], object]
    events: list[Event]
    record: list[tuple[str, str]]
    seed: int
    metrics: str | None
    doc: dict = field(default_factory=dict)  # the resolved document, for summary.json
    inputs: object = None  # cosim.inputs.InputSignals, or None
    relative_tolerance: float | None = None  # None: each FMU's DefaultExperiment, as FMPy
    output_every: int = 1  # record a row every this many macro steps
    algorithm: str | None = None  # a session's own (``session.algorithm``); None: the default
    sets: tuple = ()  # the ``--set`` texts applied, for messages that name them
    options: dict = field(default_factory=dict)  # cosim.options' without a field of their own

    @property
    def output_interval(self) -> float:
        return Clock(self.start_time, self.step).span(self.output_every)

    @property
    def n_steps(self) -> int:
        return round((self.stop_time - self.start_time) / self.step)

    def initial_values(self) -> dict[tuple[str, str], object]:
        """Every value set before the run: the defaults that absent optional outputs give
        their readers, system parameters, then seeds, then the scenario's."""
        values = dict(self.system.held)
        values.update({(n, var): v for n, c in self.system.components.items()
                       for var, v in c.parameters.items()})
        for i, (comp, var) in enumerate(self.system.seeds):
            values[(comp, var)] = self.seed + i
        values.update(self.parameters)
        return values


_SHAPES = {"system": (str, "a file name"), "steps": (dict, "a mapping of component to step"),
           "parameters": (dict, "a mapping of 'instance.variable' to a value"),
           "events": (list, "a list of {t: ..., set: {...}}"),
           "metrics": (str, "a plug-in name"), "description": (str, "text")}


def _check_shapes(doc: dict, where: str) -> None:
    for key, (kind, what) in _SHAPES.items():
        if doc.get(key) is not None and not isinstance(doc[key], kind):
            raise ConfigError(f"{where}: '{key}' must be {what}, got {brief(doc[key])}")


def _number(doc: dict, key: str, where: str, default=None) -> float:
    value = doc.get(key, default)
    if value is None:
        raise ConfigError(f"{where}: '{key}' is required")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: '{key}' must be a number, got {brief(value)}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: '{key}' must be finite, got {brief(value)}")
    return float(value)


# Above these a run needs an explicit flag (--allow-large): 10^7 steps of 0.1 s are 11.6 days
# simulated and about an hour of the loop; results.csv is estimated at BYTES_PER_VALUE a value.
LARGE_STEPS = 10**7
LARGE_BYTES = 4 << 30
BYTES_PER_VALUE = 20


def _check_clock(where: str, start: float, step: float) -> None:
    if not all(math.isfinite(x) for x in (start, step)):
        raise ConfigError(f"{where}: start_time and step must be finite, got {start:g} and "
                          f"{step:g}")
    if step <= 0:
        raise ConfigError(f"{where}: 'step' must be positive, got {step:g}")


def check_run(where: str, start: float, stop: float, step: float,
              steps: dict[str, int] | None = None, stop_where: str | None = None) -> None:
    """A finite start and a positive step, a stop after them a whole number of steps later,
    which each component's own step (``steps``) divides; ``stop_where`` names the stop time
    if it is not the file's (``where``)."""
    _check_clock(where, start, step)
    stop_where = stop_where or f"{where}: stop_time"
    if not math.isfinite(stop):
        raise ConfigError(f"{stop_where}: must be a finite number, got {stop:g}")
    n = check_horizon(start, stop, step, stop_where)
    check_steps(steps or {}, start, step, n, stop_where)


def check_size(scenario: Scenario, allow_large: bool, flag: str = "allow_large=True") -> None:
    """More than ``LARGE_STEPS`` steps or about ``LARGE_BYTES`` of results.csv needs a flag."""
    steps = scenario.n_steps
    rows = steps // max(1, getattr(scenario, "output_every", 1)) + 1  # output_interval thins
    size = rows * (len(scenario.record) + 1) * BYTES_PER_VALUE
    if allow_large or (steps <= LARGE_STEPS and size <= LARGE_BYTES):
        return
    raise ConfigError(f"{scenario.path}: {steps:.3g} steps, about {size / 2**30:.3g} GiB of "
                      f"results.csv; a run above {LARGE_STEPS:.0e} steps or "
                      f"{LARGE_BYTES >> 30} GiB needs {flag} (or a shorter run, a longer step, "
                      "fewer recorded variables)")


class Portable:
    """Which of a scenario's names a swapped system may drop (README, "Portable scenarios").

    A name 'instance.variable' that the system's instance has no variable of is dropped, with
    one note naming it, if the variable is an optional one of the instance's slot, or if it is
    not in the slot's contract at all (an implementation parameter, like our PID's
    ``controller``) and the scenario's own system (``original``, loaded only if needed) has it
    there. Anything else stays an error: a misspelt name on the scenario's own system is one."""

    def __init__(self, system: SystemSpec, original: Path | None = None) -> None:
        self.system, self.original_path, self._original = system, original, None

    def note(self, inst: str, var: str, where: str) -> str | None:
        from cosim.contracts import requirement

        mine = self.system.members.get(inst)
        if mine is None or has_variable(mine, var):
            return None
        theirs = self._theirs(inst)
        slot, contracts = self._slot(mine, theirs)
        if slot is None:
            return None
        req = requirement(contracts[slot], var)
        if req is not None:
            return (f"{where}: {inst}.{var} is an optional variable of slot {slot} that "
                    f"{mine.label} does not have; dropped") if req.optional else None
        if theirs is None or not has_variable(theirs, var):
            return None
        return (f"{where}: {inst}.{var} sets {theirs.label}, the scenario's own {inst}; it is not "
                f"in slot {slot}'s contract and {mine.label} has no such variable; dropped")

    def _slot(self, mine, theirs) -> tuple[str | None, dict | None]:
        if self.system.contracts and slot_of(self.system, mine) in self.system.contracts:
            return slot_of(self.system, mine), self.system.contracts
        if theirs is not None and self._original.contracts:
            slot = slot_of(self._original, theirs)
            return (slot, self._original.contracts) if slot in self._original.contracts \
                else (None, None)
        return None, None

    def _theirs(self, inst: str):
        if self.original_path is None:
            return None
        if self._original is None:
            import warnings

            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self._original = _system(self.original_path, None, str(self.original_path),
                                             check_contracts=False)
            except ConfigError:
                self.original_path = None
                return None
        return self._original.members.get(inst)

    def drop(self, note: str) -> None:
        import warnings

        self.system.notes.append(note)
        warnings.warn(note, SystemNote, stacklevel=3)


def _resolve(system: SystemSpec, ref, where: str, portable: Portable | None):
    """(instance, variable, its real ends) of a name, or None if ``portable`` drops it."""
    inst, var = locate(system, ref, where)
    try:
        return inst, var, ends(system, inst, var, where)
    except ConfigError:
        note = portable.note(inst, var, where) if portable is not None else None
        if note is None:
            raise
        portable.drop(note)
        return None


def assignments(mapping, where: str, system: SystemSpec, initial: bool,
                portable: Portable | None = None) -> dict:
    """{(component, variable): value} from {'instance.variable': value}, each checked and
    converted to its FMI type; ``initial`` allows fixed parameters (set before the run). A
    subsystem's input connector sets every input it feeds; ``portable`` may drop a name."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: must map 'instance.variable' to a value")
    out = {}
    for ref, value in mapping.items():
        inst, var = locate(system, ref, where)
        if unimported(system, inst):  # its variables are unknown: the value stays as written
            system.unchecked.append(f"{where}: {ref}")
            out[(inst, var)] = value
            continue
        found = _resolve(system, ref, where, portable)
        if found is None:
            continue
        for comp, var in found[2]:
            c = component(system, comp, where)
            check_settable(c, var, value, where, initial)
            out[(comp, var)] = coerce(c.variable(var, where), value, f"{where}: {ref}", c.fmi)
    return out


def with_parameters(scenario: Scenario, mapping: dict, where: str,
                    seed: int | None = None) -> Scenario:
    """The scenario started with ``mapping`` ('instance.variable' -> value, fixed parameters
    too: they are set before initialization) and, if given, another seed."""
    params = dict(scenario.parameters)
    params.update(assignments(mapping, where, scenario.system, True))
    out = dataclasses.replace(scenario, parameters=params,
                              seed=scenario.seed if seed is None else seed)
    check_one_source(out)
    return out


def parse_set_option(text: str) -> tuple[str, str]:
    """``--set instance.variable=value`` -> (reference, value text)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: write instance.variable=value")
    ref, value = text.split("=", 1)
    return ref.strip(), value.strip()


def _apply_sets(system: SystemSpec, parameters: dict, sets: list[str] | None,
                portable: Portable | None = None) -> dict:
    """Apply ``--set instance.variable=value`` options (tunable parameters and inputs only)."""
    applied = {}
    for text in sets or []:
        ref, value = parse_set_option(text)
        inst, var = locate(system, ref, f"--set {text}")
        if unimported(system, inst):
            system.unchecked.append(f"--set {text}")
            parameters[(inst, var)] = applied[ref] = value
            continue
        found = assignments({ref: value}, f"--set {text}", system, False, portable)
        parameters.update(found)
        if found:
            applied[ref] = next(iter(found.values()))
    return applied


def load_scenario(path: str | Path, *, sets: list[str] | None = None,
                  system: str | Path | None = None, swaps: dict[str, str] | None = None,
                  import_python: bool = True, **options) -> Scenario:
    """Read, resolve and check a scenario; the arguments win over the file: ``system``
    replaces its system file, ``swaps`` components of it (``cosim.system.load_system``, as
    ``import_python`` is), and ``options`` (the scenario's of ``cosim.options``: ``seed``,
    ``stop_time``, ``record``, ...) the file's keys."""
    options = run_options.keywords(options, [o.name for o in run_options.OF_SCENARIO])
    path = Path(path)
    doc = load_yaml(path)
    where = str(path)
    check_keys(doc, KEYS, where)
    _check_shapes(doc, where)
    if "system" not in doc and system is None:
        raise ConfigError(f"{where}: 'system' (the system file) is required")
    own = path.parent / file_value(doc["system"], f"{where}: system") if "system" in doc \
        else None
    other = system is not None
    if other:
        doc["system"] = str(Path(system).resolve())
    system_path = path.parent / file_value(doc["system"], f"{where}: system")
    session = _session(doc, where, system_path, other, swaps)
    if session is not None:
        swaps = {**session["swaps"], **(swaps or {})}
    system = _system(system_path, swaps, where, import_python=import_python)
    portable = Portable(system, own if swaps or other else None)
    start = _number(doc, "start_time", where, 0.0)
    step = _number(doc, "step", where, 0.1)
    _check_clock(where, start, step)
    if doc.get("stop_time") is None and "stop_time" not in options:
        raise ConfigError(f"{where}: 'stop_time' is required")
    steps = _component_steps(doc, where, system, Clock(start, step))
    parameters = assignments(doc.get("parameters") or {}, f"{where}: parameters", system, True,
                             portable)
    for ref, value in _apply_sets(system, parameters, sets, portable).items():
        doc.setdefault("parameters", {})[ref] = value
    events = []
    for i, ev in enumerate(doc.get("events") or []):
        w = f"{where}: events[{i}]"
        if not isinstance(ev, dict):
            raise ConfigError(f"{w}: must be a mapping {{t: ..., set: {{...}}}}")
        check_keys(ev, EVENT_KEYS, w)
        values = assignments(ev.get("set") or {}, w, system, initial=False, portable=portable)
        if values or not ev.get("set"):
            events.append(Event(_number(ev, "t", w), values))
    events.sort(key=lambda e: e.t)
    metrics = doc.get("metrics")
    if metrics is not None:
        from cosim.plugins import names

        if metrics not in names():
            raise ConfigError(f"{where}: unknown metrics plug-in {brief(metrics)}; valid: "
                              + (", ".join(names()) or "none installed"))
    # The stop time and the rest of the options apply to the scenario once it holds the rest.
    scenario = Scenario(path, system, start, start, step, steps, parameters, events,
                        default_record(system), 0, metrics, doc,
                        algorithm=(session or {}).get("algorithm"), sets=tuple(sets or ()))
    given = {**run_options.from_file(doc, where, path.parent, portable),
             **run_options.from_keywords(options, where)}
    scenario = run_options.apply(scenario, given)
    check_one_source(scenario)
    return scenario


def _component_steps(doc: dict, where: str, system: SystemSpec, clock: Clock) -> dict:
    """Each component's own step, in macro steps (a subsystem's: each of its components')."""
    steps = {}
    for name, value in (doc.get("steps") or {}).items():
        found = instance(system, name, f"{where}: steps")
        h = _number({"v": value}, "v", f"{where}: steps.{name}")
        if h <= 0:
            raise ConfigError(f"{where}: steps.{name} ({h:g}) must be positive")
        m = clock.whole_steps(h, f"{where}: steps.{name}")
        for comp in _components_of(system, found):
            steps[comp] = m
    return steps


def _components_of(system: SystemSpec, found) -> list[str]:
    """The real components an instance is: itself, or a subsystem's, at any depth."""
    if found.name in system.components:
        return [found.name]
    return [c for m in found.members.values() for c in _components_of(system, m)]


def check_one_source(scenario: Scenario) -> None:
    """A variable the input file feeds has no other source: no parameter (a system's, a
    scenario's, ``--set``) and no event sets it, since the file's sample would replace the
    value at once, silently."""
    inputs = scenario.inputs
    if inputs is None:
        return
    fed = set(inputs.signals)
    where, fix = str(scenario.path), "one source per variable: drop one of the two"
    flags = {}
    for text in scenario.sets:
        inst, var = locate(scenario.system, parse_set_option(text)[0], f"--set {text}")
        flags |= dict.fromkeys(scenario.system.aliases.get((inst, var), [(inst, var)]), text)
    for e in scenario.events:
        for ref in fed & set(e.values):
            raise ConfigError(f"{where}: the event at t={e.t:g} s sets {ref[0]}.{ref[1]}, which "
                              f"the input file {inputs.path} feeds before every step; {fix}")
    own = {(n, var): f"{scenario.system.path}: components.{n}.parameters"
           for n, c in scenario.system.components.items() for var in c.parameters}
    own |= {ref: f"{where}: parameters" for ref in scenario.parameters}
    own |= {ref: f"--set {text}" for ref, text in flags.items()}
    for ref in sorted(fed & set(own)):
        raise ConfigError(f"{own[ref]} sets {ref[0]}.{ref[1]}, which the input file "
                          f"{inputs.path} feeds from t0 on; {fix}")


def _session(doc: dict, where: str, system_path: Path, other_system: bool,
             swaps: dict | None) -> dict | None:
    """A live session's ``session`` key, its digests checked before anything of the system
    is loaded (``cosim.live.session``); None for a plain scenario."""
    if doc.get("session") is None:
        return None
    from cosim.live.session import check_digests, recorded

    session = recorded(doc, where)
    inputs = doc.get("inputs")
    inputs = Path(where).parent / file_value(inputs, f"{where}: inputs") if inputs else None
    check_digests(session, None if other_system else system_path,
                  {**session["swaps"], **(swaps or {})}, set(swaps or {}), inputs, where)
    return session


def algorithm_of(scenario: Scenario, asked: str | None) -> str:
    """The step algorithm of a run: the one asked for, else the session's, else Gauss-Seidel."""
    return asked or scenario.algorithm or "gauss-seidel"


def _system(path: Path, swaps: dict[str, str] | None, where: str,
            check_contracts: bool = True, import_python: bool = True) -> SystemSpec:
    """A system file, or an SSP archive's system (its parameter bindings are not applied: the
    scenario's ``parameters`` say what it starts with, as a live session's file does)."""
    if path.suffix.lower() not in (".ssp", ".ssd"):
        return load_system(path, swaps, check_contracts, import_python=import_python)
    if swaps:
        raise ConfigError(f"{where}: an SSP holds its own components; it takes no swaps")
    from cosim.ssp import read_ssp

    return read_ssp(path)[0]


def adjusted(scenario: Scenario, *, sets: list[str] | None = None,
             start_values: dict | None = None, **options) -> Scenario:
    """The scenario with ``--set`` options, start values ({'instance.variable': value}, set
    before initialization) and ``options`` (the scenario's of ``cosim.options``: ``seed``,
    ``stop_time``, ``record``, ...), each checked as if it had been in the file."""
    options = run_options.keywords(options, [o.name for o in run_options.OF_SCENARIO])
    s = run_options.apply(scenario, run_options.from_keywords(options, scenario.path))
    if sets or start_values:
        params = dict(s.parameters)
        params.update(assignments(start_values or {}, "start_values", s.system, True))
        _apply_sets(s.system, params, sets)
        s = dataclasses.replace(s, parameters=params, sets=(*s.sets, *(sets or ())))
    if s is not scenario:
        check_one_source(s)
    return s


def load_ssp_scenario(path: str | Path, sets: list[str] | None = None,
                      stop_time: float | None = None, step: float = 0.1) -> Scenario:
    """A scenario from an SSP archive: its system, parameter bindings and default experiment.

    SSP 1.0 has no macro step, events or seed declaration: the step is ``step`` and the seed is
    whatever the bindings set (change it with ``--set``).
    """
    from cosim.ssp import forget, read_ssp

    system, bound, experiment = read_ssp(path)
    try:
        return _ssp_scenario(path, system, bound, experiment, sets, stop_time, step)
    except BaseException:
        forget(system)  # the refused archive's extraction goes now, not at exit
        raise


def _ssp_scenario(path, system, bound, experiment, sets, stop_time, step) -> Scenario:
    where = f"{path}: SystemStructure.ssd"
    parameters = {}
    for (comp, var), value in bound.items():
        c = component(system, comp, where)
        check_settable(c, var, value, f"{where}: component {comp}", initial=True)
        parameters[(comp, var)] = coerce(c.variable(var, where), value,
                                         f"{where}: component {comp}: parameter {var}", c.fmi)
    for key in ("start_time", "stop_time"):
        if experiment[key] is not None and not math.isfinite(experiment[key]):
            raise ConfigError(f"{where}: DefaultExperiment {key} must be finite")
    stop = stop_time if stop_time is not None else experiment["stop_time"]
    if stop is None:
        raise ConfigError(f"{path}: the SSP has no stop time; pass --stop-time")
    start = experiment["start_time"]
    step = experiment.get("step") or step  # an SSP of libcosim's says its macro step
    steps = experiment.get("steps") or {}
    check_run(str(path), start, stop, step, steps,
              None if stop_time is None else
              run_options.BY_NAME["stop_time"].where(stop_time, path))
    _apply_sets(system, parameters, sets)
    record = default_record(system)
    seed = next((int(v) for (c, var), v in parameters.items() if var == "seed"), 0)
    doc = {"system": str(path), "start_time": start, "stop_time": stop, "step": step}
    return Scenario(Path(path), system, start, stop, step, steps, parameters, [], record, seed,
                    None, doc)
