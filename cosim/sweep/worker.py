"""What a sweep worker does for one run. It runs inside a Dask worker process.

Each worker thread keeps one ``InstancePool``, so the five FMUs are extracted and instantiated
once per worker and fmi2Reset between its runs, and one parsed copy of the base scenario.
Workers read the FMUs and write the run directories through the file system, so a remote
cluster needs the repository and the output directory at the same paths (a shared file system).
"""

from __future__ import annotations

import os
import threading
import traceback
from pathlib import Path

from cosim.errors import reason
from cosim.instances import InstancePool, thread_pool
from cosim.run import run_loaded
from cosim.scenario import Scenario, load_scenario, with_parameters
from cosim.sweep.spec import RunPlan

_LOCAL = threading.local()


def _pool() -> InstancePool:
    return thread_pool(_scratch())


def _scratch() -> str | None:
    """The Dask worker's own scratch folder: Dask removes it even when the worker crashed."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError):  # not inside a Dask worker
        return None


def base_scenario(path: str, stop_time: float | None) -> Scenario:
    """The sweep's base scenario, loaded once per thread (and again if its file changed)."""
    cache = getattr(_LOCAL, "scenarios", None)
    if cache is None:
        cache = _LOCAL.scenarios = {}
    key = (path, os.stat(path).st_mtime_ns, stop_time)
    if key not in cache:
        cache[key] = load_scenario(path, stop_time=stop_time)
    return cache[key]


def scenario_for(plan: RunPlan, base: Scenario) -> Scenario:
    """The base scenario with the run's parameters and seed."""
    return with_parameters(base, plan.parameters, f"run {plan.run_id}", plan.seed)


def run_plan(plan: RunPlan, base_path: str, stop_time: float | None, out_root: str,
             plot: bool = False, algorithm: str = "gauss-seidel") -> dict:
    """Run one plan into ``out_root/runs/<run_id>`` (opened link by link from ``out_root``,
    which the sweep holds); returns its outcome (never raises)."""
    out = Path(out_root) / "runs" / plan.run_id
    outcome = {"run_id": plan.run_id, "status": "failed", "failure": None, "wall_time_s": None,
               "metrics": {}, "worker_pid": os.getpid()}
    try:
        scenario = scenario_for(plan, base_scenario(base_path, stop_time))
        invocation = {"scenario": base_path, "sweep_run": plan.run_id,
                      "parameters": plan.parameters, "seed": plan.seed, "stop_time": stop_time,
                      "algorithm": algorithm, "plot": plot}
        # A retried run (its worker was lost) replaces what the lost attempt wrote.
        summary = run_loaded(scenario, out, invocation, progress=False, instances=_pool(),
                             overwrite=True, root=out_root)
    except Exception as exc:  # noqa: BLE001 - one bad run is recorded and the sweep goes on
        outcome["failure"] = {"reason": f"{type(exc).__name__}: {reason(exc)}",
                              "traceback": traceback.format_exc(limit=5)}
        return outcome
    outcome.update(status=summary["status"], failure=summary["failure"],
                   wall_time_s=summary["wall_time_s"], metrics=summary["metrics"],
                   instances_created=_pool().instantiated)
    return outcome
