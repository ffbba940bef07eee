"""The run matrix of the reproduction: sweep files, run on the sweeps' Dask runner.

Each experiment is a sweep file in ``scenarios/sweeps`` (``reproduce/`` and ``mismatch.yaml``),
so `lidar-esc sweep` runs any of them alone; a reduced reproduction selects a subset of their
runs. Every run lands in ``<out>/<experiment>/runs/<run-id>/`` as a sweep's runs do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import RunsFailedError  # noqa: F401 - raised by the report
from cosim.sweep.runner import SweepJob, run_sweeps
from cosim.sweep.spec import RunPlan, load_sweep
from models import thesis_tables as tt

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
SWEEPS = SCENARIOS / "sweeps"
MISMATCH_SWEEP = SWEEPS / "mismatch.yaml"
# experiment -> (its sweep file, the experiment label of its runs)
EXPERIMENTS = {
    "bands": (SWEEPS / "reproduce" / "bands.yaml", "bands"),
    "bands_esc_only": (SWEEPS / "reproduce" / "bands_esc_only.yaml", "bands"),
    "bands_esc_only_measured": (SWEEPS / "reproduce" / "bands_esc_only_measured.yaml", "bands"),
    "bands_calibrated": (SWEEPS / "reproduce" / "bands_calibrated.yaml", "bands"),
    "experiment1": (SWEEPS / "reproduce" / "experiment1.yaml", "experiment1"),
    "baselines": (SWEEPS / "reproduce" / "baselines.yaml", "experiment1"),
    "experiment2": (SWEEPS / "reproduce" / "experiment2.yaml", "experiment2"),
    "experiment2_sensitivity": (SWEEPS / "reproduce" / "experiment2_sensitivity.yaml",
                                "corridor_sensitivity"),
    "corridor_forecast": (SWEEPS / "reproduce" / "corridor_forecast.yaml", "corridor_forecast"),
    "corridor_canonical": (SWEEPS / "reproduce" / "corridor_canonical.yaml",
                           "corridor_canonical"),
    "envchange": (SWEEPS / "reproduce" / "envchange.yaml", "envchange"),
    "mismatch": (MISMATCH_SWEEP, "mismatch"),
}
METHODS = ("model-guided", "esc-only", "improved")
# Other readings, run on the wooden door at the table's ODs only: thesis-facts' ESC-only (the
# deployed loop without the look-up; esc-only is the robot's own ESC-only code), its deployed
# ESC updating every 0.5 s (the robot's updates once per cost message, every 0.3 s), and the
# thesis text's Algorithm 1 (its delta_1 chosen).
BASELINES = ("no-lookup", "thesis-0.5s", "algorithm1")
TARGETS = ("wooden_door", "white_paper")
ODS = tt.THESIS_ODS


@dataclass(frozen=True)
class RunSpec:
    """One run of the reproduction, named by what the report asks of it."""

    experiment: str  # bands, experiment1, experiment2, corridor_sensitivity, corridor_forecast,
    # corridor_canonical, envchange, mismatch
    method: str
    target: str  # a material, "corridor", a mismatch or sensitivity case, a band's plant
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


def _od(plan: RunPlan):
    """The run's OD: a grid axis, or set by a named axis (the bands' plant); None: the base
    scenario's own (the environment change)."""
    return plan.axes.get("sensor.od", plan.parameters.get("sensor.od"))


def _spec(plan: RunPlan, folder: str, experiment: str, base: Path) -> RunSpec:
    axes = plan.axes
    od = _od(plan)
    plant = str(axes.get("plant", "")).rpartition("-")[2].rstrip("0123456789")
    target = {"mismatch": axes.get("case"), "experiment2": "corridor", "bands": plant,
              "corridor_sensitivity": axes.get("case"), "corridor_forecast": "corridor",
              "corridor_canonical": "corridor"}.get(
        experiment, axes.get("sensor.target", "wooden_door"))
    return RunSpec(experiment, axes["method"], target, "env" if od is None else f"{od:g}",
                   plan.seed, base, plan.run_id, folder, tuple(plan.parameters.items()))


FORECAST = ("corridor_forecast", "corridor_canonical")  # at the canonical file's OD, all draws


def _selector(name: str, experiment: str, seeds, ods, targets, cases, starts, sensitivity,
              draws):
    seeds, ods, targets = set(seeds), {float(o) for o in ods}, set(targets)

    def keep(plan: RunPlan) -> bool:
        a = plan.axes
        if experiment in FORECAST:  # its seeds are its draws, 1 to n
            return draws is None or plan.seed <= draws
        if plan.seed not in seeds:
            return False
        if _od(plan) is not None and float(_od(plan)) not in ods:
            return False
        if "sensor.target" in a and a["sensor.target"] not in targets:
            return False
        if (name == "baselines" or experiment == "bands") and "wooden_door" not in targets:
            return False  # the baselines and the bands run on the door only
        if experiment == "bands" and starts is not None and a["carrier.x0"] not in starts:
            return False
        if experiment == "corridor_sensitivity" and sensitivity is not None:
            return a["case"] in sensitivity
        return not (name == "mismatch" and cases is not None and a["case"] not in cases)

    return keep


def band_starts(n: int | None) -> tuple[float, ...] | None:
    """The carrier.x0 values of a reduced band sweep: n of its starts, spread from the nearest
    to the farthest (None: all)."""
    if n is None:
        return None
    values = sorted({float(p.axes["carrier.x0"]) for p in load_sweep(EXPERIMENTS["bands"][0]).runs})
    picks = {round(i * (len(values) - 1) / max(n - 1, 1)) for i in range(n)}
    return tuple(values[i] for i in sorted(picks))


def _identity(sweep, plan: RunPlan) -> str:
    """What decides a run's results: its resolved scenario (every field but its file and its
    document), the sweep's stop time and algorithm. Two runs with one identity are one run."""
    from cosim.sweep.worker import base_scenario, scenario_for

    scenario = scenario_for(plan, base_scenario(str(sweep.base), sweep.stop_time))
    fields = [repr(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)
              if f.name not in ("path", "doc")]
    return repr((fields, sweep.stop_time, sweep.algorithm))


def run_matrix(seeds, ods=ODS, targets=TARGETS, experiments=None, mismatch_cases=None,
               starts: int | None = None, sensitivity_cases=None,
               corridor_draws: int | None = None
               ) -> tuple[list[SweepJob], list[RunSpec]]:
    """The sweep jobs to run into their folders, and every run they hold, for these seeds,
    ODs, targets, experiments, mismatch and corridor-sensitivity cases (None: all), number
    of band starts and of the corridor forecast's draws (None: all; the forecast runs at the
    canonical corridor's OD 0 whatever the seeds and ODs). A run that an earlier experiment
    already holds (the same identity: the mismatch study's nominal case is Experiment I's
    run) is run once: its spec names the earlier run's folder, and its own sweep leaves it
    out."""
    jobs, specs = [], []
    x0s = band_starts(starts)
    first: dict[str, tuple[str, str]] = {}  # identity -> (folder, run id) of the run made
    for name in experiments or EXPERIMENTS:
        path, experiment = EXPERIMENTS[name]
        keep = _selector(name, experiment, seeds, ods, targets, mismatch_cases, x0s,
                         sensitivity_cases, corridor_draws)
        sweep = load_sweep(path)
        made, repeated = [], set()
        for plan in (p for p in sweep.runs if keep(p)):
            spec = _spec(plan, name, experiment, sweep.base)
            earlier = first.setdefault(_identity(sweep, plan), (name, plan.run_id))
            if earlier != (name, plan.run_id):
                repeated.add(plan.run_id)
                spec = dataclasses.replace(spec, folder=earlier[0], run_id=earlier[1])
            specs.append(spec)
            made.append(plan)
        if len(made) > len(repeated):
            jobs.append(SweepJob(path, name, _without(keep, frozenset(repeated))))
    return jobs, specs


def _without(keep, repeated: frozenset):
    return lambda plan: keep(plan) and plan.run_id not in repeated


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
