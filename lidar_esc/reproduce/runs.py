"""The run matrix of the reproduction and its parallel execution through the FMU master."""

from __future__ import annotations

import os
import shutil
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models import thesis_tables as tt

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
METHODS = ("model-guided", "esc-only", "improved")
# Other readings, run on the wooden door at the table's ODs only: thesis-facts' ESC-only (the
# deployed loop without the look-up; esc-only is the robot's own ESC-only code) and its
# deployed ESC updating every 0.5 s (the robot's updates once per cost message, every 0.3 s).
BASELINES = ("no-lookup", "thesis-0.5s")
TABLE_ODS = tt.TABLE_5_5_ODS
TARGETS = ("wooden_door", "white_paper")
ODS = (0.0, 0.2, 0.6, 0.8, 1.3, 1.5, 1.9)
TARGET_X = 10.0


@dataclass(frozen=True)
class RunSpec:
    experiment: str
    method: str
    target: str
    od: str  # the directory label: "1.3" or "0-1.3-1.9"
    seed: int
    scenario: Path
    sets: tuple[str, ...] = ()  # --set options: tunable parameters
    params: tuple[tuple[str, object], ...] = ()  # set before initialization, fixed ones too

    def directory(self, root: Path) -> Path:
        return (root / "runs" / self.experiment / self.method / self.target / f"od{self.od}"
                / f"seed{self.seed}")


def dither_phase(seed: int) -> float:
    """The seed's random dither phase at t = 0, the same for every method (the robot's dither
    ran on the ROS clock, so its phase when an experiment started was arbitrary)."""
    return float(np.random.default_rng(20_000 + seed).uniform(0.0, 2.0 * np.pi))


def seed_sets(seed: int) -> tuple[str, ...]:
    """Every run of a seed shares its dither phase; the start is the scenario's own."""
    return (f"esc.dither_phase={dither_phase(seed):.6f}",)


MISMATCH_SWEEP = SCENARIOS / "sweeps" / "mismatch.yaml"
CORRIDOR_SEEDS = 3


def mismatch_specs(ods, seeds=None, cases=None) -> list[RunSpec]:
    """The model-mismatch runs: the plan of scenarios/sweeps/mismatch.yaml at its ODs that are
    in ``ods`` (at the first of ``ods`` if none is), for its seeds in ``seeds`` and ``cases``
    (None: all)."""
    from cosim.sweep.spec import load_sweep

    sweep = load_sweep(MISMATCH_SWEEP)
    wanted = {float(o) for o in ods}
    planned = {float(p.axes["sensor.od"]) for p in sweep.runs}
    specs = {}
    for plan in sweep.runs:
        od = float(plan.axes["sensor.od"])
        if planned & wanted:
            if od not in wanted:
                continue
        else:
            od = float(ods[0])
        if (cases is not None and plan.axes["case"] not in cases
                or seeds is not None and plan.seed not in seeds):
            continue
        params = {**plan.parameters, "sensor.od": od}
        spec = RunSpec("mismatch", plan.axes["method"], plan.axes["case"], f"{od:g}",
                       plan.seed, sweep.base, params=tuple(params.items()))
        specs[spec] = None  # no repeats, in plan order
    return list(specs)


def run_matrix(seeds, ods=ODS, targets=TARGETS, corridor: bool = True,
               envchange: bool = True, mismatch: bool = True,
               mismatch_cases=None) -> list[RunSpec]:
    specs = []
    for method in METHODS:
        for target in targets:
            for od in ods:
                for seed in seeds:
                    specs.append(RunSpec("experiment1", method, target, f"{od:g}", seed,
                                         SCENARIOS / "experiment1" /
                                         f"{method}_{target}_od{od:g}.yaml", seed_sets(seed)))
        if method == METHODS[-1]:
            for baseline in BASELINES:
                for od in (o for o in TABLE_ODS if o in ods and "wooden_door" in targets):
                    for seed in seeds:
                        specs.append(RunSpec("experiment1", baseline, "wooden_door", f"{od:g}",
                                             seed, SCENARIOS / "experiment1" /
                                             f"{baseline}_wooden_door_od{od:g}.yaml",
                                             seed_sets(seed)))
        if corridor:
            for od in ods:
                for seed in seeds[:CORRIDOR_SEEDS]:
                    specs.append(RunSpec("experiment2", method, "corridor", f"{od:g}", seed,
                                         SCENARIOS / "experiment2" / f"{method}_corridor.yaml",
                                         (f"sensor.od={od}",) + seed_sets(seed)))
        if envchange:
            for seed in seeds:
                specs.append(RunSpec("envchange", method, "wooden_door", "0-1.3-1.9", seed,
                                     SCENARIOS / "envchange" / f"{method}.yaml",
                                     seed_sets(seed)))
    if mismatch:
        specs += mismatch_specs(ods, seeds, mismatch_cases)
    return specs


def _run(args: tuple[RunSpec, Path, float | None]) -> tuple[RunSpec, str]:
    """One run in a pool process; its FMU instances are reused by its later runs."""
    from cosim.instances import thread_pool
    from cosim.run import run_loaded
    from cosim.scenario import load_scenario, with_parameters

    spec, root, stop_time = args
    shutil.rmtree(spec.directory(root), ignore_errors=True)  # no stale results if it fails
    try:
        scenario = load_scenario(spec.scenario, sets=list(spec.sets), seed=spec.seed,
                                 stop_time=stop_time)
        if spec.params:
            scenario = with_parameters(scenario, dict(spec.params), str(spec.scenario))
        invocation = {"scenario": str(spec.scenario), "sets": list(spec.sets),
                      "parameters": dict(spec.params), "seed": spec.seed,
                      "stop_time": stop_time, "algorithm": "gauss-seidel", "plot": False}
        summary = run_loaded(scenario, spec.directory(root), invocation, progress=False,
                             instances=thread_pool())
    except Exception as exc:  # noqa: BLE001 - one bad run must not lose the others
        return spec, f"error: {exc}"
    return spec, summary["status"]


def execute(specs: list[RunSpec], root: Path, stop_time: float | None = None,
            workers: int | None = None, progress=None) -> dict[RunSpec, str]:
    """Run every spec (one process per core); returns each run's status."""
    workers = workers or os.cpu_count() or 1
    statuses = {}
    jobs = [(s, root, stop_time) for s in specs]
    if workers == 1:
        results = map(_run, jobs)
    else:
        pool = ProcessPoolExecutor(max_workers=workers)
        results = pool.map(_run, jobs, chunksize=2)
    for i, (spec, status) in enumerate(results, 1):
        statuses[spec] = status
        if progress:
            progress(i, len(specs))
    if workers != 1:
        pool.shutdown()
    return statuses
