"""``make bench``: speed and memory figures, printed as ``BENCH <name> <value> <unit>``.

The machine is shared, so the in-process figures are CPU time (``time.process_time``, best of
a few repeats), which other processes disturb far less than wall time; every ratio compares
two measurements taken side by side in the same run, and the per-step figures' repeats are
interleaved (each round takes every measure once), so a host whose speed drifts during the
run slows them all alike:

* floor_us_per_step, models_us_per_step, models_over_floor: the default scenario (240 s, the
  five FMUs) against the same scenario on five trivial C FMUs with the same variables
  (``lidar_esc.floor``), through the same master: the FMI-call floor under any model. The
  loop alone is timed (``Execution.run`` after ``initialize``), so a run's instantiation is
  not spread over its steps;
* realtime_factor, realtime_factor_floor: simulated seconds per CPU second of those two loops;
* python_fmus_idle_us_per_step, model_work_us_per_step: the default loop on our five FMUs with
  every do_step returning at once (pythonfmu's round trips and the master, no model work), and
  what the models' work adds to it: the part of models_us_per_step that faster model code
  can remove;
* cosim_over_direct: a 300 s Experiment I run through the five FMUs over the same run in the
  plain-Python loop (``models.closed_loop``; both keep rows in memory, neither writes files);
* direct_us_per_step, cosim_added_us_per_step: that run's steps in the plain-Python loop (the
  models alone), and what the co-simulation adds to each (the master, the FMI calls, the
  wrappers): cosim_over_direct is 1 + added / direct, and a real-time factor of 1000 needs
  direct + added <= 100 us (a 0.1 s step), so the goals realtime_factor >= 1000 and
  cosim_over_direct <= 1.2 together need added <= 100 / 6 us;
* inprocess_over_fmu: that run with the five components in-process (python:, the same
  results) over the five FMUs: what the FMI round trip costs;
* per_step_overhead_us: the master's own time per macro step outside the components' calls,
  in the floor run (wall time: the timer wraps every call);
* master_us_per_step, master_over_python_fmus_idle: the master's own time a step (the loop,
  the store, results.csv's row, the observers and its calls) measured where nothing else
  runs: the default loop on the floor FMUs with the observers ``lidar-esc run`` has (its rows
  written to results.csv, none kept in memory); and its share of the idle loop on our five
  FMUs (python_fmus_idle_us_per_step, which holds the same master);
* added_less_idle_us_per_step, added_less_idle_over_python_fmus_idle: issue 37's figure,
  cosim_added_us_per_step - python_fmus_idle_us_per_step, and its ratio to the idle cost.
  It is not the master's time, which is in both terms and cancels: it is what the real run
  does that the idle one does not, the set calls (an idle loop's inputs never change, and a
  set of unchanged values is skipped) and the wrappers' work around the models, less the
  plain loop's own overhead;
* cosim_over_libcosim: our master against libcosim on the same exported SSP (120 s), wall;
* sweep_speedup_2_workers and where it falls short of 2: a 40-run sweep on 2 Dask workers
  over 1 worker (``lidar_esc.bench_sweep``);
* fmu_instantiate_ms: instantiate and initialize all five FMUs in a fresh process (cold), in
  a process that already did (warm), and fmi2Reset + initialize (what a sweep pays);
* rss_1000s_mb, rss_100000s_mb, rss_growth: the peak resident memory (getrusage) of
  ``lidar-esc run`` of Experiment I for 1,000 s and for 100,000 s (10^6 steps, every row
  recorded), each in a fresh process: memory must not grow with the run's length;
* startup_s, startup_cpu_s, run_10s_with_plot_s, plot_s: ``lidar-esc run`` of the default
  scenario for 10 s as a whole process, without and with its plot (``lidar_esc.bench_startup``).

``python -m lidar_esc.bench --loop`` prints the per-step figures only, ``--startup`` the
start-up figures only, ``--sweep`` the sweep's.
"""

from __future__ import annotations

import contextlib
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
from lidar_esc.bench_startup import bench_startup
from lidar_esc.bench_sweep import bench_sweep
from models.closed_loop import ClosedLoop, LoopConfig

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "scenarios" / "default.yaml"
EXPERIMENT_I = REPO / "scenarios" / "experiment1" / "model-guided_wooden_door_od1.3.yaml"


def _best_of(fn, repeats: int, clock=time.process_time) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = clock()
        fn()
        best = min(best, clock() - start)
    return best


def _loop_cpu(scenario, idle: bool = False, observers=None) -> float:
    """The CPU time of the run's loop alone: initialized first, then timed. ``idle``:
    with every pythonfmu model's do_step returning at once, what the five Python FMUs cost
    through the same master with no model work (their get and doStep round trips; their
    inputs never change, so the master makes no set). pythonfmu runs an FMU's Python in this
    process's interpreter, so the loaded slave classes are found among its objects and
    patched for this execution only. ``observers()``: the run's observers (a Collector)."""
    with observers() if observers else contextlib.nullcontext([Collector()]) as seen:
        execution = Execution(scenario, observers=seen)
        execution.initialize()
        with _idle_slaves() if idle else contextlib.nullcontext():
            start = time.process_time()
            execution.run()
            return time.process_time() - start


@contextlib.contextmanager
def _run_observers():
    """What ``lidar-esc run`` observes a run with, the rows written to results.csv in a
    temporary folder (the metrics read that file back after the run)."""
    from cosim.observers import CSVWriter
    from cosim.safefs import Folder

    with tempfile.TemporaryDirectory() as tmp:
        folder = Folder.open(tmp)
        try:
            yield [CSVWriter(folder)]
        finally:
            folder.close()


@contextlib.contextmanager
def _idle_slaves():
    import gc

    from pythonfmu import Fmi2Slave

    slaves = {type(o) for o in gc.get_objects() if isinstance(o, Fmi2Slave)}
    kept = {cls: cls.__dict__.get("do_step") for cls in slaves}
    try:
        for cls in slaves:
            cls.do_step = lambda self, t, h: True
        yield
    finally:
        for cls, fn in kept.items():
            if fn is None:
                del cls.do_step
            else:
                cls.do_step = fn


def _overhead(scenario) -> float:
    """The master's own time per step: the loop's wall time less the time inside the
    components' calls (both wall: the timer wraps every call)."""
    timer = FMITimer()
    execution = Execution(scenario, observers=[Collector()], timer=timer)
    execution.run()
    return (execution.loop_seconds - timer.seconds) / scenario.n_steps


def _ssp_pair(repeats: int) -> tuple[float, float]:
    """The same 120 s exported SSP in our master (Jacobi, as libcosim) and in libcosim."""
    from cosim.libcosim_run import run_ssp_in_libcosim
    from cosim.scenario import load_ssp_scenario
    from lidar_esc.export import export

    with tempfile.TemporaryDirectory() as tmp:
        ssp = export(DEFAULT, tmp)["ssp"]
        recorded = [("sensor", "R"), ("esc", "R_ref"), ("carrier", "x")]
        scenario = dataclasses.replace(load_ssp_scenario(ssp, stop_time=120.0),
                                       record=recorded)
        wall = time.perf_counter
        ours = _best_of(lambda: simulate(scenario, algorithm="jacobi"), repeats, wall)
        theirs = _best_of(lambda: run_ssp_in_libcosim(ssp, 120.0, 0.1, recorded), repeats, wall)
    return ours, theirs


_INSTANTIATE = """
import json, sys, time
from pathlib import Path
from cosim.scenario import load_scenario
from lidar_esc.bench_live import bench_live
s = load_scenario(sys.argv[1])
init = {}
for (c, v), val in s.initial_values().items():
    init.setdefault(c, {})[v] = val
out = {}
for label in ("cold", "warm"):
    comps = [spec.kind.instance(spec, Path(sys.argv[2], label, n))
             for n, spec in s.system.components.items()]
    start = time.process_time()
    for c in comps:
        c.initialize(s.start_time, s.stop_time, init.get(c.name, {}))
    out[label] = time.process_time() - start
    if label == "warm":
        start = time.process_time()
        for c in comps:
            c.reset()
            c.initialize(s.start_time, s.stop_time, init.get(c.name, {}))
        out["reset"] = time.process_time() - start
print(json.dumps(out))
"""


def _instantiate_times() -> dict[str, float]:
    """Timed in a fresh interpreter: the first instantiation pays the FMUs' imports."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-c", _INSTANTIATE, str(EXPERIMENT_I), tmp],
                              capture_output=True, text=True, check=True, cwd=REPO)
    return json.loads(done.stdout.strip().splitlines()[-1])


_PEAK_RSS = """
import resource, sys
from cosim.run import run_scenario
summary = run_scenario(sys.argv[1], sys.argv[2], stop_time=float(sys.argv[3]), progress=False)
assert summary["status"] == "completed", summary["failure"]
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def _peak_rss_mb(stop_time: float) -> float:
    """Peak RSS of ``lidar-esc run`` (results, metrics and plot) in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-c", _PEAK_RSS, str(EXPERIMENT_I),
                               str(Path(tmp) / "run"), repr(stop_time)],
                              capture_output=True, text=True, check=True, cwd=REPO)
    return int(done.stdout.strip().splitlines()[-1]) / 1024.0


def _floor(scenario, tmp: str):
    """The scenario with every FMU swapped for its trivial C twin."""
    from lidar_esc.floor import floor_fmus

    swaps = {name: str(path) for name, path in floor_fmus(scenario.system, Path(tmp)).items()}
    return load_scenario(scenario.path, swaps=swaps)


def _interleaved(measures: dict, repeats: int) -> dict[str, float]:
    """Each measure's best over ``repeats`` rounds, every round taking each measure once in
    turn: a machine whose speed drifts (a shared host) then slows every measure alike, so
    the ratios between them hold; measured one after another, a drift between two measures
    went into their ratio."""
    best = dict.fromkeys(measures, float("inf"))
    for _ in range(repeats):
        for name, measure in measures.items():
            best[name] = min(best[name], measure())
    return best


def loop_figures(repeats: int) -> dict[str, tuple[float, str]]:
    """The per-step figures: our loop, the floor, the direct loop, in-process."""
    default = load_scenario(DEFAULT)
    span = default.stop_time - default.start_time
    scenario = load_scenario(EXPERIMENT_I)
    cfg = LoopConfig(od=1.3, target="wooden_door", start_range_m=1.0, duration_s=300.0,
                     method="thesis-deployed", seed=1)
    in_process = load_scenario(EXPERIMENT_I, system=REPO / "scenarios" / "systems" /
                               "loop_python.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        floor_scenario = _floor(default, tmp)
        m = _interleaved({
            "models": lambda: _loop_cpu(default),
            "floor": lambda: _loop_cpu(floor_scenario),
            "idle": lambda: _loop_cpu(default, idle=True),
            "master": lambda: _loop_cpu(floor_scenario, observers=_run_observers),
            "overhead": lambda: _overhead(floor_scenario),
            "cosim": lambda: _loop_cpu(scenario),
            "direct": lambda: _best_of(lambda: ClosedLoop(cfg).run(), 1),
            "python": lambda: _loop_cpu(in_process)}, repeats)
    models, floor, idle, master, overhead, cosim, direct, python = (
        m[k] for k in ("models", "floor", "idle", "master", "overhead", "cosim", "direct",
                       "python"))
    n = default.n_steps
    added = (cosim - direct) / scenario.n_steps * 1e6
    return {"floor_us_per_step": (floor / n * 1e6, "us"),
            "models_us_per_step": (models / n * 1e6, "us"),
            "models_over_floor": (models / floor, "ratio"),
            "realtime_factor": (span / models, "sim_s_per_cpu_s"),
            "realtime_factor_floor": (span / floor, "sim_s_per_cpu_s"),
            "python_fmus_idle_us_per_step": (idle / n * 1e6, "us"),
            "model_work_us_per_step": ((models - idle) / n * 1e6, "us"),
            "per_step_overhead_us": (overhead * 1e6, "us"),
            "master_us_per_step": (master / n * 1e6, "us"),
            "master_over_python_fmus_idle": (master / idle, "ratio"),
            "cosim_over_direct": (cosim / direct, "ratio"),
            "direct_us_per_step": (direct / scenario.n_steps * 1e6, "us"),
            "cosim_added_us_per_step": (added, "us"),
            "added_less_idle_us_per_step": (added - idle / n * 1e6, "us"),
            "added_less_idle_over_python_fmus_idle": ((added - idle / n * 1e6) / (idle / n * 1e6),
                                                      "ratio"),
            "inprocess_over_fmu": (python / cosim, "ratio"),
            "cosim_300s_cpu": (cosim, "s"), "direct_300s_cpu": (direct, "s"),
            "inprocess_300s_cpu": (python, "s")}


def bench(repeats: int = 5) -> dict[str, tuple[float, str]]:
    out = loop_figures(repeats)
    ours_ssp, theirs_ssp = _ssp_pair(3)
    inst = _instantiate_times()
    out.update(bench_sweep())
    short, long = _peak_rss_mb(1000.0), _peak_rss_mb(100000.0)
    out.update(bench_live(repeats))
    out.update(bench_startup(repeats))
    out.update({
        "cosim_over_libcosim": (ours_ssp / theirs_ssp, "ratio"),
        "fmu_instantiate_ms": (inst["cold"] * 1e3, "ms"),
        "fmu_instantiate_warm_ms": (inst["warm"] * 1e3, "ms"),
        "fmu_reset_and_init_ms": (inst["reset"] * 1e3, "ms"),
        "ssp_120s_ours_wall": (ours_ssp, "s"), "ssp_120s_libcosim_wall": (theirs_ssp, "s"),
        "rss_1000s_mb": (short, "MB"), "rss_100000s_mb": (long, "MB"),
        "rss_growth": (long / short, "ratio"),
        "cores": (float(os.cpu_count() or 1), "count"),
        "load_average_1min": (os.getloadavg()[0], "processes")})
    return out


def main() -> None:
    figures = (loop_figures(5) if "--loop" in sys.argv[1:] else
               bench_startup(5) if "--startup" in sys.argv[1:] else
               bench_sweep() if "--sweep" in sys.argv[1:] else bench())
    for name, (value, unit) in figures.items():
        print(f"BENCH {name} {value:.4g} {unit}", flush=True)


if __name__ == "__main__":
    main()
