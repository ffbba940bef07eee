"""Experiment I of the reproduction (thesis 5.3.1): Tables 5.5 to 5.9 as bands over the
unknowns (``band_report``), how far the deployed ESC moves, the other readings of the thesis's
methods, and the three methods from one start (figures, time to the optimum)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import band_report, figures
from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce.checks import Check, table
from lidar_esc.reproduce.runs import BASELINES, METHODS, RunSpec
from models import thesis_tables as tt
from models.model_guided import esc_preset

TABLE_ODS = tt.TABLE_5_5_ODS
THESIS_ROW = {"model-guided": "model-guided", "thesis-0.5s": "model-guided",
              "algorithm1": "model-guided", "esc-only": "esc-only", "no-lookup": "esc-only"}


def start_range(specs: list[RunSpec]) -> float:
    """The start of the Experiment I scenario files, read from them (all the same)."""
    starts = {10.0 - float(yaml.safe_load(s.scenario.read_text())["parameters"]["carrier.x0"])
              for s in specs if s.experiment == "experiment1"}
    if len(starts) != 1:
        raise ValueError(f"Experiment I scenarios start at different ranges: {sorted(starts)}")
    return starts.pop()


@dataclass
class Cells:
    """Per-run metrics of Experiment I, by (method, target, od)."""

    specs: list[RunSpec]
    root: Path

    def values(self, name: str, method: str, od: float, target: str = "wooden_door"):
        return an.metric(self.specs, self.root, name, experiment="experiment1", method=method,
                         target=target, od=f"{od:g}")

    def median(self, name: str, method: str, od: float, target: str = "wooden_door") -> float:
        return an.median(self.values(name, method, od, target))

    def cell(self, name, method, od, fmt="{:.1f}", target="wooden_door") -> str:
        return an.median_range(self.values(name, method, od, target), fmt)

    def runs(self, method: str, od: float, target: str = "wooden_door") -> list[RunSpec]:
        return [s for s in self.specs if s.experiment == "experiment1" and s.method == method
                and s.target == target and s.od == f"{od:g}"]


def movement(runs: list[bd.Run], ods) -> str:
    """How far the deployed ESC moved after it took over (the band runs), next to the robot."""
    rows = []
    for od in ods:
        rs = bd.select(runs, "model-guided", od)
        sw = an.median([r.value("handover_range_m") for r in rs])
        fin = an.median([r.value("final_mean_range_m") for r in rs])
        lu = tt.DEPLOYED_LOOKUP[tt.EI_OF_OD[od]]
        implied = tt.implied_final_range("model-guided", od)
        rows.append([f"{od:g}", f"{sw:.2f} -> {fin:.2f} ({fin - sw:+.2f})",
                     f"{lu:.2f} -> {implied:.2f} ({implied - lu:+.2f})"])
    robot = esc_preset("thesis-deployed")
    return "\n\n".join([
        "### 4.13 How far the deployed ESC moves once it takes over",
        "R at the hand-over to the ESC -> final mean R (change), medians over the band runs on "
        f"the in-experiment plant. The ESC runs once per cost message (every "
        f"{robot.cost_message_scans} scans, {robot.esc.update_period:g} s at 10 Hz, as the "
        "robot's pred.py, twist.py and controllers.py chain them). The robot's own move is "
        "from its look-up value to the range its Tables 5.8 and 5.9 imply.",
        table(["OD", "model-guided (model)", "robot: look-up -> implied final"], rows)])


def readings(c: Cells, ods) -> str:
    """The thesis's methods in their other readings, from the scenario files' start."""
    key = "settling_time_trend_s"
    rows = [[m] + [f"{c.cell(key, m, od)}; {c.cell('final_mean_range_m', m, od, '{:.2f}')}"
                   for od in ods] for m in ("model-guided",) + BASELINES + ("esc-only",)]
    return "\n\n".join([
        "### 4.14 Other readings of the thesis's methods",
        "From the scenario files' start: settling on R's trend (s); final mean range (m), "
        "median (min to max) over seeds. `algorithm1` is the thesis text's switching (EI "
        "changes re-initialize through the look-up; delta_1 = "
        f"{esc_preset('algorithm1').supervisor.delta1:g} m, chosen: the thesis gives none); "
        "`no-lookup` and `thesis-0.5s` are thesis-facts' readings of ESC-only and of the "
        "deployed ESC's timing.",
        table(["method"] + [f"OD {od:g}" for od in ods], rows)])


def time_to_optimum(c: Cells, ods, targets) -> str:
    rows = [[target, method] + [c.cell("time_to_optimum_s", method, od, target=target)
                                for od in ods]
            for target in targets for method in METHODS]
    return "\n\n".join(["### Time to stay within 0.1 m of the true optimum (s)",
                        table(["target", "method"] + [f"OD {od:g}" for od in ods], rows)])


def section(specs, root: Path, out: Path, seeds, ods, targets) -> tuple[str, list[Check], Cells]:
    c = Cells(specs, root)
    table_ods = [od for od in TABLE_ODS if od in ods]
    bands_text, checks = band_report.section(specs, root, ods)
    runs = bd.load(specs, root)
    start = start_range(specs)
    parts = ["## 4. Experiment I (thesis 5.3.1)",
             "The thesis gives no start for Experiment I, no dither phase, and not the plant "
             "its runs met. Tables 5.5 to 5.9 are therefore bands over those unknowns (4.1 to "
             "4.12); the rest of this section runs the scenario files' one start, "
             f"{start:g} m, seeds {list(seeds)}.", bands_text]
    if runs and table_ods:
        parts.append(movement(runs, table_ods))
    if table_ods:
        parts.append(readings(c, table_ods))
    parts.append(time_to_optimum(c, ods, targets))
    for target in targets:
        for method in METHODS:
            panels = [(f"OD {od:g}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                          "esc.R_ref", "ei.EI"]))
                      for od in ods for s in c.runs(method, od, target) if s.seed == seeds[0]]
            name = f"fig5_11_{target}_{method}.png"
            figures.runs(panels, out / name)
            parts.append(f"![{method} on the {target}]({name})")
    return "\n\n".join(p for p in parts if p), checks, c
