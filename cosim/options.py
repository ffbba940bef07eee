"""The run options, one table (``OPTIONS``): an option is added here, once.

From it come the command line's flags (``lidar_esc.cli``), the library's keywords
(``cosim.run.simulate``, ``run_scenario``, ``prepared``; ``cosim.scenario.load_scenario`` for
those of the scenario), the scenario file's keys, run.json's record of an invocation and the
checkpoint's sealed copy of it (``cosim.checkpoint``), summary.json's resolved record
(``cosim.run.resolved``), a live session's replay file and README's list (``markdown``).

An option of the scenario (one with a ``check``) is checked by that one function whether its
value comes from the scenario file or from a keyword (a flag), and the message names where it
came from: ``s.yaml: output_interval: ...`` (the file's key), or ``s.yaml:
output_interval=0.15: ...`` (a keyword, which the command line says as ``--output-interval
0.15``: ``lidar_esc.cli.cli_words``). The others are checked where
they act: ``sets``, ``start_values``, ``system`` and ``swaps`` as the scenario is loaded,
``algorithm``, ``checkpoint_every`` and ``allow_large`` before the run starts.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cosim.clock import Clock
from cosim.errors import ConfigError, brief

MAX_STEPS = 10**9  # rows of a run; far beyond any scenario, short of exhausting the disk


@dataclass(frozen=True)
class Given:
    """Where a value came from: ``where`` names it in messages; a relative file name in it is
    relative to ``folder``; ``portable`` (``cosim.scenario.Portable``, a scenario file's)
    says which names a swapped system may drop."""

    where: str
    folder: Path = Path()
    portable: object = None


@dataclass(frozen=True)
class Option:
    name: str  # the library's keyword, run.json's key
    flag: str | None  # the command line's; None: the library's only
    help: str
    type: type = str  # of one value on the command line; bool: a switch
    metavar: str | None = None
    many: str | None = None  # "append" (the flag repeats) or "+" (values after one flag)
    key: str | None = None  # the scenario file's key, and summary.json's
    field: str | None = None  # the Scenario attribute it sets; None: Scenario.options[name]
    check: Callable | None = None  # (value, scenario, Given) -> the checked value
    recorded: Callable | None = None  # scenario -> summary.json's value (default: the field's)
    json: tuple = ()  # the types run.json may hold (default: from type and many)
    default: object = None  # an absent value (a file's: checked as if given, unless None)
    run_only: bool = False  # `run`'s (run_scenario's) only, not `check`'s or `live`'s
    in_options: bool = False  # run.json holds it in its "options" object (as it always has)
    choices: Callable[[], tuple] | None = None
    from_cli: Callable | None = None  # the command line's value -> the library's
    to_json: Callable | None = None  # the library's value -> run.json's (default: as it is)

    def where(self, value, file=None) -> str:
        """The keyword and its value, as a message names them (after the scenario ``file``
        they apply to, if given)."""
        shown = (" ".join(str(v) for v in value) if isinstance(value, list | tuple)
                 else brief(str(value) if isinstance(value, Path) else value))
        return f"{file}: {self.name}={shown}" if file is not None else f"{self.name}={shown}"

    def json_types(self) -> tuple:
        if self.json:
            return self.json
        if self.many:
            return (list, type(None))
        return {bool: (bool,), float: (int, float, type(None)), int: (int, type(None))}.get(
            self.type, (str, type(None)))

    def json_default(self):
        """Its value in a run.json that does not name it (an older run's): not given."""
        if dict in self.json_types():
            return {}
        if self.many == "append":
            return []
        return False if self.type is bool else None

    def value_of(self, scenario):
        """summary.json's record of it: the scenario's value as the file would say it."""
        if self.recorded is not None:
            return self.recorded(scenario)
        if self.field is None:
            return scenario.options.get(self.name)
        return getattr(scenario, self.field)


# --- the checks ---------------------------------------------------------------------------------
def number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: must be a number, got {brief(value)}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: must be a finite number, got {brief(value)}")
    return float(value)


def check_horizon(start: float, stop: float, step: float, where: str) -> int:
    """The number of steps from ``start`` to ``stop`` (named by ``where``): at least one, at
    most ``MAX_STEPS``, a whole number (``Clock``). ``start`` and ``step`` are finite and the
    step positive (the caller's check, naming their own keys)."""
    if stop <= start:
        raise ConfigError(f"{where}: must be after 'start_time' ({start:g}), got {stop:g}")
    if step > stop - start:
        raise ConfigError(f"{where}: the run ({stop - start:g} s) must be a whole number of "
                          f"steps of {step:g} s, at least one")
    n = (stop - start) / step
    if n > MAX_STEPS:
        raise ConfigError(f"{where}: {n:.3g} steps is more than {MAX_STEPS:.0e}; use a longer "
                          "step or a shorter run")
    return Clock(start, step).whole_steps(stop, where, since_t0=True)


def check_steps(steps: dict[str, int], start: float, step: float, n: int, where: str) -> None:
    """Each component's own step (``steps``: macro steps) divides the run of ``n`` steps."""
    clock = Clock(start, step)
    for name, m in steps.items():
        if n % m:
            # FMI 2.0 forbids a step past the stopTime given in fmi2SetupExperiment.
            fits = " or ".join(f"{clock.time(k * m):.15g}" for k in (n // m, n // m + 1))
            raise ConfigError(f"{where}: steps.{name} ({clock.span(m):g} s) must divide the "
                              f"run ({clock.span(n):g} s), or its last step would end after "
                              f"the stop time; use stop_time {fits}")


def _stop_time(value, s, given: Given) -> float:
    stop = number(value, given.where)
    n = check_horizon(s.start_time, stop, s.step, given.where)
    check_steps(s.steps, s.start_time, s.step, n, given.where)
    return stop


def check_seed(system, seed: int, where: str) -> None:
    """The seed (plus i for the i-th seeded variable) fits every variable it goes to."""
    from cosim.specs import component
    from cosim.values import coerce

    for i, (comp, var) in enumerate(system.seeds):
        c = component(system, comp, where)
        if not c.imported:
            continue  # validate_system listed it
        coerce(c.variable(var, where), seed + i, f"{where} as {comp}.{var}", c.fmi)


def _seed(value, s, given: Given) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**32:
        raise ConfigError(f"{given.where}: must be an integer in [0, 2^32), got "
                          f"{str(value)[:40]}")
    check_seed(s.system, value, given.where)
    return value


def _record(value, s, given: Given) -> list[tuple[str, str]]:
    if not isinstance(value, list | tuple) or not all(isinstance(r, str) for r in value):
        raise ConfigError(f"{given.where}: must be a list of 'instance.variable', got "
                          f"{brief(value)}")
    from cosim.names import recorded

    return recorded(s.system, value, given.where, given.portable)


def _output_every(value, s, given: Given) -> int:
    """Macro steps between recorded rows: the interval is a whole number of steps."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise ConfigError(f"{given.where}: must be a positive number of seconds, got "
                          f"{brief(value)}")
    if value / s.step > MAX_STEPS:  # (1e308 / 0.1 is no number of steps at all)
        raise ConfigError(f"{given.where}: {value:g} s is more than {MAX_STEPS:.0e} steps; at "
                          "most the run's length is useful")
    return Clock(s.start_time, s.step).whole_steps(value, given.where)


def _inputs(value, s, given: Given):
    from cosim.inputs import InputSignals
    from cosim.yamlfile import file_value

    name = file_value(str(value) if isinstance(value, Path) else value, given.where)
    return InputSignals(given.folder / name, s.system)


def _tolerance(value, s, given: Given) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and 0 < value < 1):
        raise ConfigError(f"{given.where}: must be a number between 0 and 1, like 1e-6, got "
                          f"{brief(value)}")
    return float(value)


def swaps_of(texts: list[str]) -> dict[str, str]:
    """``--swap INSTANCE=SOURCE`` texts as ``swaps``: {instance: source}."""
    swaps = {}
    for text in texts:
        name, sep, source = text.partition("=")
        if not sep or not name.strip() or not source.strip():
            raise ConfigError(f"--swap {text!r}: write INSTANCE=FMU_PATH, "
                              "INSTANCE=SUBSYSTEM.yaml or INSTANCE=python:module:Class")
        swaps[name.strip()] = source.strip()
    return swaps


def _algorithms() -> tuple:
    from cosim.algorithms import ALGORITHMS

    return tuple(ALGORITHMS)


def _absolute(path) -> str:
    return str(Path(path).resolve())


def _absolute_swaps(swaps: dict) -> dict:
    return {k: v if v.startswith("python:") else _absolute(v) for k, v in swaps.items()}


def _recorded_inputs(s) -> str | None:
    # Absolute: a resume reads the file by the path run.json gives, resolved at the run.
    return None if s.inputs is None else str(Path(s.inputs.path).resolve())


# --- the table ----------------------------------------------------------------------------------
OPTIONS = (
    Option("sets", "--set", "start a tunable parameter or an input at VALUE (repeatable)",
           metavar="INSTANCE.VARIABLE=VALUE", many="append", json=(list,)),
    Option("seed", "--seed", "the run's seed, instead of the scenario's", int, metavar="N",
           key="seed", field="seed", check=_seed, default=0),
    Option("stop_time", "--stop-time", "simulated seconds, instead of the scenario's, a whole "
           "number of steps", float, metavar="S", key="stop_time", field="stop_time",
           check=_stop_time),
    Option("algorithm", "--algorithm", "step algorithm (default: a session file's own, else "
           "gauss-seidel)", json=(str,), choices=_algorithms),
    Option("system", "--system", "run the scenario on this system file instead of its own",
           metavar="FILE", to_json=_absolute),
    Option("swaps", "--swap", "replace a component by an FMU (a path), a subsystem file "
           "(.yaml) or python:module:Class, keeping its slot and parameters (repeatable)",
           metavar="INSTANCE=SOURCE", many="append", json=(dict,), from_cli=swaps_of,
           to_json=_absolute_swaps),
    Option("start_values", None, "{'instance.variable': value} of any parameter, fixed ones "
           "too, set before initialization", json=(dict,)),
    Option("record", "--record", "record only these variables (default: the scenario's, or "
           "every output)", metavar="INSTANCE.VARIABLE", many="+", key="record",
           field="record", check=_record,
           recorded=lambda s: [f"{c}.{v}" for c, v in s.record], in_options=True),
    Option("output_interval", "--output-interval", "a row every S seconds, a whole number of "
           "steps (default: every step)", float, metavar="S", key="output_interval",
           field="output_every", check=_output_every, recorded=lambda s: s.output_interval,
           in_options=True),
    Option("input_file", "--input-file", "input signals (time, then instance.variable "
           "columns), as FMPy reads them: linear for continuous Reals, held for the rest",
           metavar="CSV", key="inputs", field="inputs", check=_inputs,
           recorded=_recorded_inputs, to_json=_absolute, in_options=True),
    Option("relative_tolerance", "--relative-tolerance", "for FMUs with their own solver "
           "(default: each FMU's DefaultExperiment tolerance, as FMPy)", float, metavar="TOL",
           key="relative_tolerance", field="relative_tolerance", check=_tolerance,
           in_options=True),
    Option("checkpoint_every", "--checkpoint-every", "save a resumable checkpoint every T "
           "simulated seconds, a whole number of steps", float, metavar="T", run_only=True),
    Option("allow_large", "--allow-large", "allow a run above 10^7 steps or about 4 GiB of "
           "results", bool, run_only=True),
)
BY_NAME = {o.name: o for o in OPTIONS}
OF_SCENARIO = tuple(o for o in OPTIONS if o.check is not None)  # in the order they apply
# Checked as the scenario is loaded; the rest without a check are the run's (run_scenario's).
OF_LOADING = ("sets", "start_values", "system", "swaps")


def keywords(given: dict, allowed) -> dict:
    """The library's keyword arguments of the table named in ``allowed``, without the Nones
    (a keyword not given); a name outside them is the caller's mistake (TypeError)."""
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise TypeError(f"unknown argument {unknown[0]!r}; valid: {', '.join(allowed)}")
    return {k: v for k, v in given.items() if v is not None}


def scenario_names() -> tuple:
    """The keywords that change the scenario: loading's and those with a check."""
    return (*OF_LOADING, *(o.name for o in OF_SCENARIO))


def apply(scenario, values: dict[str, tuple[object, Given]]):
    """The scenario with each option of ``values`` ({name: (value, Given)}) checked and set,
    in the table's order (the stop time before what depends on it)."""
    import dataclasses

    for option in OF_SCENARIO:
        if option.name not in values:
            continue
        value, given = values[option.name]
        checked = option.check(value, scenario, given)
        if option.field is None:
            changes = {"options": {**scenario.options, option.name: checked}}
        else:
            changes = {option.field: checked}
        scenario = dataclasses.replace(scenario, **changes)
    return scenario


def from_file(doc: dict, where: str, folder: Path, portable=None) -> dict:
    """{name: (value, Given)} of the options a scenario file gives (``apply``'s), with the
    defaults of those it leaves out."""
    out = {}
    for o in OF_SCENARIO:
        value = doc.get(o.key, o.default)
        if value is not None:
            out[o.name] = (value, Given(f"{where}: {o.key}", folder, portable))
    return out


def from_keywords(options: dict, file) -> dict:
    """{name: (value, Given)} of the keywords given for the options of the scenario ``file``;
    a relative file name in them is relative to the working folder."""
    return {o.name: (options[o.name], Given(o.where(options[o.name], file)))
            for o in OF_SCENARIO if options.get(o.name) is not None}


def recorded(scenario) -> dict:
    """The scenario's options as summary.json (and a session's replay file) records them,
    by their scenario file keys."""
    return {o.key: o.value_of(scenario) for o in OF_SCENARIO}


def to_invocation(options: dict) -> dict:
    """run.json's record of the options given ({name: value}; the rest as not given)."""
    doc: dict = {"options": {}}
    for o in OPTIONS:
        value = options.get(o.name)
        if value is None or value == [] or value == {}:
            value = o.json_default()
        elif o.to_json is not None:
            value = o.to_json(value)
        elif isinstance(value, list | tuple):
            value = list(value)
        if not o.in_options:
            doc[o.name] = value
        elif value is not None:
            doc["options"][o.name] = value
    return doc


def of_invocation(invocation: dict, names) -> dict:
    """The keywords ``names`` as a run.json (``to_invocation``'s, checked by
    ``cosim.checkpoint.check_invocation``) gives them."""
    return {n: (invocation["options"] if BY_NAME[n].in_options else invocation).get(n)
            for n in names}


def markdown() -> str:
    """README's list of the options."""
    rows = ["| Flag | Keyword | Scenario key | What it does |", "|---|---|---|---|"]
    for o in OPTIONS:
        flag = "" if o.flag is None else f"`{o.flag}{' ' + _metavar(o) if _metavar(o) else ''}`"
        key = f"`{o.key}`" if o.key else ""
        only = " (`run` only)" if o.run_only else ""
        rows.append(f"| {flag} | `{o.name}` | {key} | {o.help}{only} |")
    return "\n".join(rows) + "\n"


def _metavar(o: Option) -> str:
    if o.type is bool:
        return ""
    name = o.metavar or o.name.upper()
    return f"{name} ..." if o.many == "+" else name


BEGIN, END = "<!-- run options: python -m cosim.options README.md -->\n", "<!-- end -->\n"


def rewrite(readme: Path) -> bool:
    """Put ``markdown()`` between the markers of ``readme``; whether it changed."""
    text = readme.read_text()
    head, sep, rest = text.partition(BEGIN)
    _, sep2, tail = rest.partition(END)
    if not sep or not sep2:
        raise SystemExit(f"{readme}: no {BEGIN.strip()} ... {END.strip()} block")
    new = head + BEGIN + markdown() + END + tail
    if new != text:
        readme.write_text(new)
    return new != text


if __name__ == "__main__":
    if len(sys.argv) > 1:
        print(f"{sys.argv[1]}: {'rewritten' if rewrite(Path(sys.argv[1])) else 'up to date'}")
    else:
        print(markdown(), end="")
