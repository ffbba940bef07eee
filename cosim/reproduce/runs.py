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
# A second Table 5.5 baseline, run on the wooden door at the table's ODs only: thesis-facts'
# reading of ESC-only, the deployed loop without the look-up (esc-only is the robot's own
# ESC-only code).
BASELINES = ("no-lookup",)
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
    sets: tuple[str, ...] = ()

    def directory(self, root: Path) -> Path:
        return (root / "runs" / self.experiment / self.method / self.target / f"od{self.od}"
                / f"seed{self.seed}")


def start_range(seed: int) -> float:
    """The seed's random start range, the same for every method (uniform 1 to 4 m)."""
    return float(np.random.default_rng(10_000 + seed).uniform(1.0, 4.0))


def dither_phase(seed: int) -> float:
    """The seed's random dither phase at t = 0, the same for every method (the robot's dither
    ran on the ROS clock, so its phase when an experiment started was arbitrary)."""
    return float(np.random.default_rng(20_000 + seed).uniform(0.0, 2.0 * np.pi))


def seed_sets(seed: int, start: bool = True) -> tuple[str, ...]:
    phase = (f"esc.dither_phase={dither_phase(seed):.6f}",)
    return ((f"carrier.x0={TARGET_X - start_range(seed):.6f}",) if start else ()) + phase


def run_matrix(seeds, ods=ODS, targets=TARGETS, corridor: bool = True,
               envchange: bool = True) -> list[RunSpec]:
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
                specs.append(RunSpec("experiment2", method, "corridor", f"{od:g}", seeds[0],
                                     SCENARIOS / "experiment2" / f"{method}_corridor.yaml",
                                     (f"sensor.od={od}",) + seed_sets(seeds[0], start=False)))
        if envchange:
            for seed in seeds:
                specs.append(RunSpec("envchange", method, "wooden_door", "0-1.3-1.9", seed,
                                     SCENARIOS / "envchange" / f"{method}.yaml",
                                     seed_sets(seed, start=False)))
    return specs


def _run(args: tuple[RunSpec, Path, float | None]) -> tuple[RunSpec, str]:
    """One run in a pool process; its FMU instances are reused by its later runs."""
    from cosim.instances import thread_pool
    from cosim.run import run_scenario

    spec, root, stop_time = args
    shutil.rmtree(spec.directory(root), ignore_errors=True)  # no stale results if it fails
    try:
        summary = run_scenario(spec.scenario, spec.directory(root), sets=list(spec.sets),
                               seed=spec.seed, stop_time=stop_time, progress=False, plot=False,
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
