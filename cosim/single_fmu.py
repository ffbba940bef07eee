"""One FMU as a scenario, run as ``fmpy simulate Model.fmu`` runs it (FMPy 0.3.32,
``fmpy.simulation.simulate_fmu`` for co-simulation):

* start and stop time: the FMU's DefaultExperiment, else 0 and start + 1 s;
* the communication step: its ``fixedInternalStepSize`` (FMI 3), else its DefaultExperiment
  ``stepSize``, doubled while the run would take more than 1000 steps; else FMPy's
  ``auto_interval`` of the run (500 to 1000 steps of a round size); a row every step;
* what is recorded: every output (``--record`` names others);
* ``--set VAR=VALUE``: a start value of a parameter or an input (fixed ones too), set before
  Initialization Mode as FMPy's ``start_values``; ``--input-file`` in FMPy's layout (``time``,
  then a column per variable); the tolerance: the FMU's own DefaultExperiment's, or none.

The component's instance name is its model identifier (letters, digits and ``_``), so the
results' columns read ``Model.variable``; a variable is named as in the FMU (``pid.k``), with
or without that prefix.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from cosim.errors import ConfigError, brief

MAX_STEPS = 1000  # FMPy doubles the output interval until the run has at most this many


def instance_name(md) -> str:
    """The model identifier as an instance name (``cosim.yamlfile.NAME``)."""
    name = re.sub(r"\W", "_", str(md.coSimulation.modelIdentifier))[:64] or "fmu"
    return f"_{name[:63]}" if name[0].isdigit() else name


def experiment(md, stop_time: float | None = None) -> tuple[float, float, float]:
    """(start, stop, step) as FMPy's simulate_fmu chooses them for this model description."""
    exp = md.defaultExperiment
    start = float(exp.startTime) if exp is not None and exp.startTime is not None else 0.0
    if stop_time is None:
        stop_time = (float(exp.stopTime) if exp is not None and exp.stopTime is not None
                     else start + 1.0)
    span = stop_time - start
    fixed = getattr(md.coSimulation, "fixedInternalStepSize", None)
    if fixed is not None:
        step = float(fixed)
    elif exp is not None and exp.stepSize is not None:
        step = float(exp.stepSize)
    else:
        from fmpy.util import auto_interval

        return start, stop_time, float(auto_interval(span)) if span > 0 else 1.0
    while span / step > MAX_STEPS:
        step *= 2
    return start, stop_time, step


def _whole_steps(where: str, start: float, stop: float, step: float, md) -> float:
    """The stop time of the last whole step: the master's steps are all of one size. FMPy
    does the same for an FMU that cannot handle a variable step, and shortens the last step
    of one that can; either way one warning line says so."""
    import warnings

    from cosim.clock import Clock
    from cosim.errors import SystemWarning

    if not all(math.isfinite(x) for x in (start, stop, step)) or step <= 0:
        return stop  # cosim.scenario.check_run names it
    clock = Clock(start, step)
    n = clock.index(stop)
    if n < 1 or n.denominator == 1:
        return stop
    end = clock.time(math.floor(n))
    shorter = "shortens its last step to reach it" if \
        md.coSimulation.canHandleVariableCommunicationStepSize else "ends there too"
    warnings.warn(f"{where}: {stop - start:g} s is not a whole number of steps of {step:g} s; "
                  f"the run ends at {end:g} s (FMPy {shorter}); --stop-time chooses another",
                  SystemWarning, stacklevel=3)
    return end


def qualified(name: str, instance: str, variables: set[str]) -> str:
    """'instance.variable' for a variable named as in the FMU, or already so."""
    if name in variables:
        return f"{instance}.{name}"
    if name.startswith(f"{instance}.") and name[len(instance) + 1:] in variables:
        return name
    from cosim.errors import suggest

    raise ConfigError(f"the FMU has no variable {brief(name)}" + suggest(name, variables,
                                                                         "variables"))


def load_fmu_scenario(path: str | Path, sets: list[str] | None = None,
                      stop_time: float | None = None, record: list[str] | None = None):
    """A scenario of the FMU alone (the module docstring)."""
    from cosim.checks import validate_system
    from cosim.entries import fmu_component
    from cosim.fmufile import read_fmu
    from cosim.names import recorded
    from cosim.options import BY_NAME
    from cosim.scenario import Scenario, assignments, check_run, parse_set_option
    from cosim.specs import SystemSpec

    path = Path(path)
    where = str(path)
    model = read_fmu(path.resolve(), where)
    spec = fmu_component(instance_name(model), path.resolve(), where, model)
    name = spec.name
    system = SystemSpec(path, {name: spec}, [], [])
    validate_system(system)
    variables = {v.name for v in model.modelVariables}
    start, stop, step = experiment(model, stop_time)
    stop = _whole_steps(where, start, stop, step, model)
    check_run(f"{where} (its DefaultExperiment, as FMPy reads it)", start, stop, step,
              stop_where=None if stop_time is None else BY_NAME["stop_time"].where(stop_time,
                                                                                   where))
    values = {}
    for text in sets or []:
        ref, value = parse_set_option(text)
        values[qualified(ref, name, variables)] = value
    parameters = assignments(values, "--set", system, initial=True)
    record = recorded(system, None if record is None else
                      [qualified(r, name, variables) for r in record],
                      BY_NAME["record"].where(record or [], where))
    doc = {"system": str(path), "start_time": start, "stop_time": stop, "step": step,
           "description": f"{path.name} alone, as fmpy simulate runs it"}
    return Scenario(path, system, start, stop, step, {}, parameters, [], record, 0, None, doc)
