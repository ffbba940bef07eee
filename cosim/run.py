"""``lidar-esc run``: validate a scenario, run it, and write results, summary and plot."""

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
    for pkg in ("lidar-esc", "fmpy", "pythonfmu", "numpy"):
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


def run_scenario(path: str | Path, out: str | Path, sets: list[str] | None = None,
                 seed: int | None = None, stop_time: float | None = None,
                 algorithm: str = "gauss-seidel", progress: bool = True,
                 plot: bool = True) -> dict:
    """Run one scenario into ``out``; returns the summary (its 'status' says how it ended)."""
    if str(path).endswith(".ssp"):
        if seed is not None:
            raise ConfigError(f"{path}: an SSP declares no seed parameter; use --set "
                              "instance.seed=N")
        scenario = load_ssp_scenario(path, sets=sets, stop_time=stop_time)
    else:
        scenario = load_scenario(path, sets=sets, seed=seed, stop_time=stop_time)
    out = Path(out)
    execution = Execution(scenario, algorithm)
    execution.preflight()
    out.mkdir(parents=True, exist_ok=True)  # only once the scenario is known to be valid
    collector = Collector()
    execution.observers = [CSVWriter(out / "results.csv"), collector]
    if progress:
        execution.observers.append(Progress())
    with _stop_on_signals(execution):
        result = execution.run()
    summary = {"status": result.status, "seed": scenario.seed,
               "wall_time_s": result.wall_time_s, "steps_done": result.steps_done,
               "failure": result.failure, "scenario": resolved(scenario, algorithm),
               "versions": _versions(), "metrics": {}}
    if scenario.metrics and collector.rows:
        cols = collector.arrays()
        extension = plugin(scenario.metrics)
        summary["metrics"] = extension.metrics(cols, scenario)
        if plot:
            extension.plot(cols, out / "plot.png", scenario)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
