"""One run: validate a scenario, run it, and write results, summary and plot; or run it in
memory (``simulate``)."""

from __future__ import annotations

import contextlib
import json
import platform
import signal
import threading
from importlib.metadata import version
from pathlib import Path

from cosim.errors import ConfigError
from cosim.execution import Execution
from cosim.observers import Collector, CSVWriter, Progress
from cosim.plugins import plugin
from cosim.scenario import Scenario, load_scenario, load_ssp_scenario


def _versions() -> dict:
    out = {"python": platform.python_version()}
    from importlib.metadata import packages_distributions

    own = packages_distributions().get("cosim", [])  # the distribution that installed us
    for pkg in (*own, "fmpy", "pythonfmu", "numpy"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # noqa: BLE001 - a missing distribution is not worth failing a run for
            out[pkg] = None
    return out


@contextlib.contextmanager
def _stop_on_signals(execution: Execution):
    """SIGINT and SIGTERM ask the execution to stop after the current step (status
    'interrupted', results kept) instead of raising inside an FMU call."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request_stop(signum, frame):
        execution.stop_requested = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def resolved(s: Scenario, algorithm: str) -> dict:
    return {
        "file": str(s.path), "system": str(s.system.path), "algorithm": algorithm,
        "start_time": s.start_time, "stop_time": s.stop_time, "step": s.step,
        "steps": {k: v * s.step for k, v in s.steps.items()},
        "parameters": {f"{c}.{v}": val for (c, v), val in s.parameters.items()},
        "events": [{"t": e.t, "set": {f"{c}.{v}": val for (c, v), val in e.values.items()}}
                   for e in s.events],
        "seed": s.seed, "metrics": s.metrics,
        "components": {n: {"fmu": str(c.fmu), "parameters": c.parameters}
                       for n, c in s.system.components.items()},
    }


def _load(path, sets, seed, stop_time) -> Scenario:
    if str(path).endswith(".ssp"):
        if seed is not None:
            raise ConfigError(f"{path}: an SSP declares no seed parameter; use --set "
                              "instance.seed=N")
        return load_ssp_scenario(path, sets=sets, stop_time=stop_time)
    return load_scenario(path, sets=sets, seed=seed, stop_time=stop_time)


class SimulationFailedError(RuntimeError):
    """``simulate`` ended before the stop time; ``results`` holds the rows up to the end."""

    def __init__(self, status: str, failure: dict | None, results: dict) -> None:
        where = (f"{failure['component']} failed at t={failure['time_s']:g} s: "
                 f"{failure['reason']}" if failure else status)
        super().__init__(where)
        self.status, self.failure, self.results = status, failure, results


def simulate(scenario: str | Path | Scenario, sets: list[str] | None = None,
             seed: int | None = None, stop_time: float | None = None,
             algorithm="gauss-seidel", observers=(), instances=None,
             manipulators=None) -> dict:
    """Run a scenario (a file, an SSP or a loaded ``Scenario``) in memory, writing nothing;
    returns {'time' or 'instance.variable': numpy array}. A run that does not complete raises
    ``SimulationFailedError`` carrying the results so far."""
    if not isinstance(scenario, Scenario):
        scenario = _load(scenario, sets, seed, stop_time)
    collector = Collector()
    execution = Execution(scenario, algorithm, observers=[collector, *observers],
                          instances=instances, manipulators=manipulators)
    result = execution.run()
    if result.status != "completed":
        raise SimulationFailedError(result.status, result.failure, collector.arrays())
    return collector.arrays()


def run_scenario(path: str | Path, out: str | Path, sets: list[str] | None = None,
                 seed: int | None = None, stop_time: float | None = None,
                 algorithm: str = "gauss-seidel", progress: bool = True,
                 plot: bool = True, checkpoint_every: float | None = None,
                 instances=None, observers=()) -> dict:
    """Run one scenario into ``out``; returns the summary (its 'status' says how it ended).

    With ``checkpoint_every`` (simulated seconds) the run saves ``out/checkpoint.json``
    (every FMU's serialized state and the master's) so that ``resume_run(out)`` can continue
    it after a crash or a kill. ``instances`` (an ``InstancePool``) lends FMU instances that
    outlive the run, for many runs in one process. ``observers`` see the run next to the
    results file.
    """
    scenario = _load(path, sets, seed, stop_time)
    if checkpoint_every is not None and not (
            0 < checkpoint_every <= scenario.stop_time - scenario.start_time):
        raise ConfigError(f"--checkpoint-every must be positive and at most the run's "
                          f"{scenario.stop_time - scenario.start_time:g} s, got "
                          f"{checkpoint_every:g}")
    out = Path(out)
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"--out {out}: {parent} is a file, not a folder; choose another "
                              "--out")
    invocation = {"scenario": str(Path(path).resolve()), "sets": list(sets or []),
                  "seed": seed, "stop_time": stop_time, "algorithm": algorithm,
                  "checkpoint_every": checkpoint_every, "plot": plot}
    return run_loaded(scenario, out, invocation, progress, instances, observers)


def run_loaded(scenario: Scenario, out: str | Path, invocation: dict, progress: bool = False,
               instances=None, observers=()) -> dict:
    """Run an already loaded scenario; ``invocation`` goes to run.json (how to run it again)."""
    out = Path(out)
    execution = Execution(scenario, invocation.get("algorithm", "gauss-seidel"),
                          instances=instances)
    execution.preflight()
    out.mkdir(parents=True, exist_ok=True)  # only once the scenario is known to be valid
    (out / "run.json").write_text(json.dumps(invocation, indent=2) + "\n")
    return _execute(execution, out, invocation, progress, CSVWriter(out / "results.csv"),
                    observers=observers)


def resume_run(out: str | Path, progress: bool = True) -> dict:
    """Continue a run from its last checkpoint; the results equal an uninterrupted run."""
    out = Path(out)
    try:
        invocation = json.loads((out / "run.json").read_text())
        checkpoint = json.loads((out / "checkpoint.json").read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{out}: no checkpoint to resume ({Path(exc.filename).name} is "
                          "missing; run with --checkpoint-every)") from None
    scenario = _load(invocation["scenario"], invocation["sets"], invocation["seed"],
                     invocation["stop_time"])
    execution = Execution(scenario, invocation["algorithm"])
    execution.restore = checkpoint
    execution.checkpoint_path = out / "checkpoint.json"  # named in errors; rewritten if enabled
    writer = CSVWriter(out / "results.csv", keep_rows=checkpoint["rows"])
    kept = (out / "results.csv").read_text().splitlines()[1: 1 + checkpoint["rows"]]
    preload = [[float(v) for v in line.split(",")] for line in kept]
    return _execute(execution, out, invocation, progress, writer, preload)


def _execute(execution: Execution, out: Path, invocation: dict, progress: bool,
             writer: CSVWriter, preload: list | None = None, observers=()) -> dict:
    scenario = execution.scenario
    collector = Collector()
    execution.observers = [writer, collector, *observers]
    if progress:
        execution.observers.append(Progress())
    if invocation.get("checkpoint_every"):
        execution.checkpoint_every = invocation["checkpoint_every"]
        execution.checkpoint_path = out / "checkpoint.json"
    with _stop_on_signals(execution):
        result = execution.run()
    if preload:
        collector.rows[:0] = preload
    summary = {"status": result.status, "seed": scenario.seed,
               "wall_time_s": result.wall_time_s, "steps_done": result.steps_done,
               "failure": result.failure,
               "scenario": resolved(scenario, execution.algorithm.name),
               "versions": _versions(), "metrics": {}}
    if scenario.metrics and collector.rows:
        cols = collector.arrays()
        extension = plugin(scenario.metrics)
        summary["metrics"] = extension.metrics(cols, scenario)
        if invocation.get("plot", True):
            extension.plot(cols, out / "plot.png", scenario)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
