"""``make bench``'s sweep figures: the 40-run sweep ``scenarios/sweeps/bench40.yaml`` on one
and on two local Dask workers, one after the other in this process, and where the speed-up
falls short of 2:

* sweep_speedup_2_workers: the throughput on 2 workers over 1 (wall time, cluster start and
  close included: parallel speed-up is a wall-time figure), each after what the process
  does once whatever the count of workers (Dask's import);
* sweep_fixed_s_1_worker, sweep_fixed_s_2_workers: what does not run in parallel, the wall
  time outside the runs (from the call to the first run's start: the sweep file, the
  cluster's start and each worker's imports; after the last run's end: the cluster's close);
* sweep_runs_speedup_2_workers: the speed-up of the runs alone (first start to last end);
* sweep_cores_1_worker, sweep_cores_2_workers: the cores the runs got, their CPU time over
  the runs' wall time (at most 1 and 2): on a shared machine the others' load takes the rest;
* sweep_run_cpu_2_over_1: the CPU a run takes with 2 workers over with 1 (medians, each
  worker's first run left out): above 1, the two workers slow each other down (caches or
  execution units the cores share, or the machine's other load);
* sweep_init_ms_first_run, sweep_init_ms_other_runs: a run's ``Execution.initialize`` (the
  five FMUs instantiated, or reset, and initialized) in a worker's first run and in its
  others, medians over the 2-worker sweep: a worker instantiates once, then resets.

With F the fixed times, R the runs' time, C the CPU ratio and K the cores, the speed-up is
(F1 + R1) / (F2 + R2) with R2 ~ R1 C K1 / K2: the fixed times weigh more the faster the
runs are, and a busy machine's other load sets K2.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

REPO = Path(__file__).resolve().parents[1]
SWEEP_40 = REPO / "scenarios" / "sweeps" / "bench40.yaml"


def timed_run_plan(plan, base_path, stop_time, out_root, plot: bool = False,
                   algorithm: str = "gauss-seidel") -> dict:
    """``cosim.sweep.worker.run_plan``, with its start and end (wall clock, shared by the
    machine's processes), the CPU it took, its initialization's wall time and its worker:
    runs in a Dask worker."""
    from cosim.execution import Execution
    from cosim.sweep.worker import run_plan

    spent = []
    initialize = Execution.initialize

    def timed(self) -> None:
        begin = time.perf_counter()
        try:
            initialize(self)
        finally:
            spent.append(time.perf_counter() - begin)

    start, cpu = time.time(), time.process_time()
    with mock.patch.object(Execution, "initialize", timed):
        outcome = run_plan(plan, base_path, stop_time, out_root, plot=plot,
                           algorithm=algorithm)
    outcome["bench"] = {"start": start, "end": time.time(), "init": sum(spent),
                        "cpu": time.process_time() - cpu, "pid": os.getpid()}
    return outcome


def _sweep(workers: int) -> dict:
    """The timed sweep's wall time, fixed time, runs' time, CPU per run, first-run extra."""
    from cosim.sweep import runner

    with tempfile.TemporaryDirectory() as tmp, \
            mock.patch.object(runner, "run_plan", timed_run_plan):
        begin = time.time()
        result = runner.run_sweep(SWEEP_40, tmp, workers=workers, progress=False, plot=False)
        wall = time.time() - begin
    if result.count("completed") != len(result.outcomes):
        raise RuntimeError("the benchmark sweep had failed runs")
    timed = [o["bench"] for o in result.outcomes.values()]
    first, last = min(t["start"] for t in timed), max(t["end"] for t in timed)
    by_worker: dict[int, list] = {}
    for t in sorted(timed, key=lambda t: t["start"]):
        by_worker.setdefault(t["pid"], []).append(t)
    later = [t for runs in by_worker.values() for t in runs[1:]]
    return {"throughput": len(timed) / wall, "fixed": wall - (last - first),
            "runs": last - first, "cpu": statistics.median(t["cpu"] for t in later),
            "cores": sum(t["cpu"] for t in timed) / (last - first),
            "init_first": statistics.median(runs[0]["init"] for runs in by_worker.values()),
            "init_other": statistics.median(t["init"] for t in later)}


def _warm_up() -> None:
    """What this process does once for any number of workers (it imports Dask, the files
    come into the page cache), done before either sweep is timed, so that neither pays it
    (the first sweep timed used to)."""
    from cosim.sweep import runner

    with runner._local_client(1) as client:
        client.submit(os.getpid, pure=False).result()


def bench_sweep() -> dict[str, tuple[float, str]]:
    _warm_up()
    one, two = _sweep(1), _sweep(2)
    return {"sweep_speedup_2_workers": (two["throughput"] / one["throughput"], "ratio"),
            "sweep_1_worker_throughput": (one["throughput"], "runs_per_s"),
            "sweep_2_workers_throughput": (two["throughput"], "runs_per_s"),
            "sweep_fixed_s_1_worker": (one["fixed"], "s"),
            "sweep_fixed_s_2_workers": (two["fixed"], "s"),
            "sweep_runs_speedup_2_workers": (one["runs"] / two["runs"], "ratio"),
            "sweep_cores_1_worker": (one["cores"], "cores"),
            "sweep_cores_2_workers": (two["cores"], "cores"),
            "sweep_run_cpu_2_over_1": (two["cpu"] / one["cpu"], "ratio"),
            "sweep_init_ms_first_run": (two["init_first"] * 1e3, "ms"),
            "sweep_init_ms_other_runs": (two["init_other"] * 1e3, "ms")}
