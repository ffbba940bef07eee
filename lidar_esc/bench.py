"""``make bench``: speed figures, printed as ``BENCH <name> <value> <unit>``.

Every ratio compares two measurements taken side by side in the same process run:

* cosim_over_direct: a 300 s Experiment I run through the five FMUs, over the same run in the
  plain-Python loop (both keep rows in memory, neither writes files or computes metrics);
* inprocess_over_fmu: the same run with the five components in-process (python:, the same
  results) over the five FMUs: what the FMI round trip costs;
* cosim_over_libcosim: our master against libcosim on the same exported SSP (120 s);
* realtime_factor: simulated seconds per wall second of the 300 s five-FMU run;
* sweep_speedup_2_workers: the throughput of a 40-run sweep on 2 Dask workers over 1 worker;
* fmu_instantiate_ms: instantiate and initialize all five FMUs, in a fresh process (cold), in
  a process that already ran them (warm), and fmi2Reset + initialize (what a sweep pays);
* per_step_overhead_us: the master's own time per macro step, outside the FMUs' C functions.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cosim.execution import Execution, FMITimer
from cosim.observers import Collector
from cosim.run import simulate
from cosim.scenario import load_scenario
from lidar_esc.bench_live import bench_live
from models.closed_loop import ClosedLoop, LoopConfig

REPO = Path(__file__).resolve().parents[1]
EXPERIMENT_I = REPO / "scenarios" / "experiment1" / "model-guided_wooden_door_od1.3.yaml"
SWEEP_40 = REPO / "scenarios" / "sweeps" / "bench40.yaml"


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _ssp_pair(repeats: int) -> tuple[float, float]:
    """The same 120 s exported SSP in our master (Jacobi, as libcosim) and in libcosim."""
    from cosim.libcosim_run import run_ssp_in_libcosim
    from cosim.scenario import load_ssp_scenario
    from lidar_esc.export import export

    with tempfile.TemporaryDirectory() as tmp:
        ssp = export(REPO / "scenarios" / "default.yaml", tmp)["ssp"]
        recorded = [("sensor", "R"), ("esc", "R_ref"), ("carrier", "x")]
        scenario = dataclasses.replace(load_ssp_scenario(ssp, stop_time=120.0),
                                       record=recorded)
        ours = _best_of(lambda: simulate(scenario, algorithm="jacobi"), repeats)
        theirs = _best_of(lambda: run_ssp_in_libcosim(ssp, 120.0, 0.1, recorded), repeats)
    return ours, theirs


_INSTANTIATE = """
import json, sys, time
from pathlib import Path
from cosim.archive import extract
from cosim.component import FMUComponent
from cosim.scenario import load_scenario
from lidar_esc.bench_live import bench_live
s = load_scenario(sys.argv[1])
init = {}
for (c, v), val in s.initial_values().items():
    init.setdefault(c, {})[v] = val
out = {}
for label in ("cold", "warm"):
    comps = [FMUComponent(spec, str(extract(spec.fmu, Path(sys.argv[2], label, n), n)))
             for n, spec in s.system.components.items()]
    start = time.perf_counter()
    for c in comps:
        c.initialize(s.start_time, s.stop_time, init.get(c.name, {}))
    out[label] = time.perf_counter() - start
    if label == "warm":
        start = time.perf_counter()
        for c in comps:
            c.reset()
            c.initialize(s.start_time, s.stop_time, init.get(c.name, {}))
        out["reset"] = time.perf_counter() - start
print(json.dumps(out))
"""


def _instantiate_times() -> dict[str, float]:
    """Timed in a fresh interpreter: the first instantiation pays the FMUs' imports."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-c", _INSTANTIATE, str(EXPERIMENT_I), tmp],
                              capture_output=True, text=True, check=True, cwd=REPO)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _overhead(scenario) -> tuple[float, float]:
    """(master time per step in us, share of the loop spent inside the FMUs)."""
    timer = FMITimer()
    execution = Execution(scenario, observers=[Collector()], timer=timer)
    execution.run()
    own = execution.loop_seconds - timer.seconds
    return own / scenario.n_steps * 1e6, timer.seconds / execution.loop_seconds


def _sweep_throughput(workers: int) -> float:
    """Runs per second of the 40-run sweep, cluster start included."""
    from cosim.sweep.runner import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = run_sweep(SWEEP_40, tmp, workers=workers, progress=False, plot=False)
        wall = time.perf_counter() - start
    if result.count("completed") != len(result.outcomes):
        raise RuntimeError("the benchmark sweep had failed runs")
    return len(result.outcomes) / wall


def bench(repeats: int = 3) -> dict[str, tuple[float, str]]:
    cfg = LoopConfig(od=1.3, target="wooden_door", start_range_m=2.5, duration_s=300.0,
                     method="thesis-deployed", seed=1)
    scenario = load_scenario(EXPERIMENT_I)
    cosim = _best_of(lambda: Execution(scenario, observers=[Collector()]).run(), repeats)
    direct = _best_of(lambda: ClosedLoop(cfg).run(), repeats)
    in_process = load_scenario(EXPERIMENT_I, system=REPO / "scenarios" / "systems" /
                               "loop_python.yaml")
    python = _best_of(lambda: Execution(in_process, observers=[Collector()]).run(), repeats)
    overhead_us, fmi_share = _overhead(scenario)
    ours_ssp, theirs_ssp = _ssp_pair(repeats)
    inst = _instantiate_times()
    one, two = _sweep_throughput(1), _sweep_throughput(2)
    return {**bench_live(repeats), "cosim_over_direct": (cosim / direct, "ratio"),
            "inprocess_over_fmu": (python / cosim, "ratio"),
            "cosim_over_libcosim": (ours_ssp / theirs_ssp, "ratio"),
            "realtime_factor": (300.0 / cosim, "sim_s_per_wall_s"),
            "sweep_speedup_2_workers": (two / one, "ratio"),
            "fmu_instantiate_ms": (inst["cold"] * 1e3, "ms"),
            "fmu_instantiate_warm_ms": (inst["warm"] * 1e3, "ms"),
            "fmu_reset_and_init_ms": (inst["reset"] * 1e3, "ms"),
            "per_step_overhead_us": (overhead_us, "us"),
            "fmi_share_of_loop": (fmi_share, "ratio"),
            "cosim_300s_wall": (cosim, "s"), "direct_300s_wall": (direct, "s"),
            "inprocess_300s_wall": (python, "s"),
            "ssp_120s_ours_wall": (ours_ssp, "s"), "ssp_120s_libcosim_wall": (theirs_ssp, "s"),
            "sweep_1_worker_throughput": (one, "runs_per_s"),
            "sweep_2_workers_throughput": (two, "runs_per_s"),
            "cores": (float(os.cpu_count() or 1), "count")}


def main() -> None:
    for name, (value, unit) in bench().items():
        print(f"BENCH {name} {value:.4g} {unit}", flush=True)


if __name__ == "__main__":
    main()
