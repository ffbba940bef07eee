"""The run matrix of the reproduction: sweep files, run on the sweeps' Dask runner.

Each experiment is a sweep file in ``scenarios/sweeps`` (``reproduce/`` and ``mismatch.yaml``),
so `lidar-esc sweep` runs any of them alone; a reduced reproduction selects a subset of their
runs. Every run lands in ``<out>/<experiment>/runs/<run-id>/`` as a sweep's runs do.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cosim.sweep.runner import SweepJob, run_sweeps
from cosim.sweep.spec import RunPlan, load_sweep
from models import thesis_tables as tt

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
SWEEPS = SCENARIOS / "sweeps"
MISMATCH_SWEEP = SWEEPS / "mismatch.yaml"
# experiment -> (its sweep file, the experiment label of its runs)
EXPERIMENTS = {
    "experiment1": (SWEEPS / "reproduce" / "experiment1.yaml", "experiment1"),
    "baselines": (SWEEPS / "reproduce" / "baselines.yaml", "experiment1"),
    "experiment2": (SWEEPS / "reproduce" / "experiment2.yaml", "experiment2"),
    "envchange": (SWEEPS / "reproduce" / "envchange.yaml", "envchange"),
    "mismatch": (MISMATCH_SWEEP, "mismatch"),
}
METHODS = ("model-guided", "esc-only", "improved")
# Other readings, run on the wooden door at the table's ODs only: thesis-facts' ESC-only (the
# deployed loop without the look-up; esc-only is the robot's own ESC-only code) and its
# deployed ESC updating every 0.5 s (the robot's updates once per cost message, every 0.3 s).
BASELINES = ("no-lookup", "thesis-0.5s")
TARGETS = ("wooden_door", "white_paper")
ODS = tt.THESIS_ODS


class RunsFailedError(RuntimeError):
    """Runs of the reproduction did not complete; no report is built from them."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction, named by what the report asks of it."""

    experiment: str  # experiment1, experiment2, envchange or mismatch
    method: str
    target: str  # a material, "corridor", or a mismatch case
    od: str  # the OD label: "1.3", or "env" for the environment change
    seed: int
    scenario: Path  # the sweep's base scenario
    run_id: str
    folder: str  # the sweep's folder under the reproduction's output
    params: tuple[tuple[str, object], ...] = ()

    def directory(self, root: Path) -> Path:
        return root / self.folder / "runs" / self.run_id


def seeds_available() -> list[int]:
    """The seeds Experiment I's sweep file lists (the most a reproduction can use)."""
    return sorted({p.seed for p in load_sweep(EXPERIMENTS["experiment1"][0]).runs})


def _spec(plan: RunPlan, folder: str, experiment: str, base: Path) -> RunSpec:
    axes = plan.axes
    od = axes.get("sensor.od")
    target = {"mismatch": axes.get("case"), "experiment2": "corridor"}.get(
        experiment, axes.get("sensor.target", "wooden_door"))
    return RunSpec(experiment, axes["method"], target, "env" if od is None else f"{od:g}",
                   plan.seed, base, plan.run_id, folder, tuple(plan.parameters.items()))


def _selector(name: str, seeds, ods, targets, cases):
    seeds, ods, targets = set(seeds), {float(o) for o in ods}, set(targets)

    def keep(plan: RunPlan) -> bool:
        a = plan.axes
        if plan.seed not in seeds:
            return False
        if "sensor.od" in a and float(a["sensor.od"]) not in ods:
            return False
        if "sensor.target" in a and a["sensor.target"] not in targets:
            return False
        if name == "baselines" and "wooden_door" not in targets:
            return False  # the baselines run on the door only
        return not (name == "mismatch" and cases is not None and a["case"] not in cases)

    return keep


def run_matrix(seeds, ods=ODS, targets=TARGETS, experiments=None,
               mismatch_cases=None) -> tuple[list[SweepJob], list[RunSpec]]:
    """The sweep jobs to run into their folders, and every run they hold, for these seeds,
    ODs, targets, experiments and mismatch cases (None: all)."""
    jobs, specs = [], []
    for name in experiments or EXPERIMENTS:
        path, experiment = EXPERIMENTS[name]
        keep = _selector(name, seeds, ods, targets, mismatch_cases)
        sweep = load_sweep(path)
        plans = [p for p in sweep.runs if keep(p)]
        if not plans:
            continue
        jobs.append(SweepJob(path, name, keep))
        specs += [_spec(p, name, experiment, sweep.base) for p in plans]
    return jobs, specs


def check_selection(ods, targets) -> None:
    """ODs and targets the reproduction's sweep files hold (a ConfigError naming the rest)."""
    from cosim.errors import ConfigError

    unknown = [f"{od:g}" for od in ods if float(od) not in {float(o) for o in ODS}]
    if unknown:
        raise ConfigError(f"--od {', '.join(unknown)}: the reproduction runs the thesis's ODs "
                          f"only: {', '.join(f'{o:g}' for o in ODS)}")
    unknown = [str(t) for t in targets if t not in TARGETS]
    if unknown:
        raise ConfigError(f"--target {', '.join(unknown)}: the reproduction's targets are "
                          f"{', '.join(TARGETS)}")


def execute(jobs: list[SweepJob], specs: list[RunSpec], root: Path,
            workers: int | None = None, progress: bool = False) -> dict[RunSpec, str]:
    """Run the jobs into ``root`` on the sweeps' Dask runner (each job's folder is a sweep's,
    so the runs already complete there are kept); returns each run's status."""
    results = run_sweeps([SweepJob(j.path, root / j.out, j.select) for j in jobs], workers,
                         progress=progress, plot=False)
    status = {(str(j.out), rid): o["status"]
              for j, r in zip(jobs, results, strict=True) for rid, o in r.outcomes.items()}
    return {s: status.get((s.folder, s.run_id), "not run") for s in specs}


def failure(spec: RunSpec, root: Path) -> str:
    """The recorded reason a run did not complete."""
    import json

    try:
        doc = json.loads((spec.directory(root) / "summary.json").read_text())
    except (OSError, ValueError):
        return "no summary.json"
    return str((doc.get("failure") or {}).get("reason") or doc.get("status"))
