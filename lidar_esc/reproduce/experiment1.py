"""Experiment I of the reproduction (thesis 5.3.1): Tables 5.5 to 5.9, the two settling
definitions, the fidelity targets and why the deployed ESC moves (or not)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import figures
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, table
from lidar_esc.reproduce.runs import BASELINES, METHODS, RunSpec
from models import thesis_tables as tt
from models.dither import DitherParams
from models.model_guided import esc_preset
from models.run_metrics import DITHER_PERIOD_S, centred_mean, final_window

TABLE_ODS = tt.TABLE_5_5_ODS
THESIS_ROW = {"model-guided": "model-guided", "thesis-0.5s": "model-guided",
              "esc-only": "esc-only", "no-lookup": "esc-only"}
SETTLING = {"trend": "settling_time_trend_s", "raw": "settling_time_s"}
FACTOR = 1.5  # fidelity: settling within this factor of the thesis's
RANGE_TOL = 0.3  # fidelity: final range within this of the range Tables 5.8 and 5.9 imply


def start_range(specs: list[RunSpec]) -> float:
    """The documented start of Experiment I, read from its scenario files (all the same)."""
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


def _thesis(method: str, table: dict, od: float):
    row = THESIS_ROW.get(method)
    return table[row][TABLE_ODS.index(od)] if row else "-"


def _tables(c: Cells, methods, ods, key: str = "trend") -> list[str]:
    label = {"trend": "R's trend", "raw": "raw R"}
    other = "raw" if key == "trend" else "trend"
    tables = ((f"Table 5.5: settling time on {label[key]} (s), the definition the thesis follows",
               SETTLING[key], tt.TABLE_5_5_SETTLING_S, "{:.1f}"),
              (f"Table 5.5 on {label[other]} (s)", SETTLING[other], tt.TABLE_5_5_SETTLING_S,
               "{:.1f}"),
              ("Table 5.6: final mean cost", "final_mean_cost", tt.TABLE_5_6_COST, "{:.2f}"),
              ("Table 5.7: final mean intensity", "final_mean_intensity", tt.TABLE_5_7_INTENSITY,
               "{:.0f}"),
              ("Table 5.8: final mean PN", "final_mean_pn", tt.TABLE_5_8_PN, "{:.1f}"),
              ("Table 5.9: final mean FOV (m^2)", "final_mean_fov", tt.TABLE_5_9_FOV, "{:.2f}"),
              ("Final mean range (m); thesis: implied by Tables 5.8 and 5.9 (Eq. 4.1)",
               "final_mean_range_m", None, "{:.2f}"))
    parts = []
    for title, name, thesis, fmt in tables:
        rows = []
        for method in methods:
            row = [method]
            for od in ods:
                row.append(c.cell(name, method, od, fmt))
                if thesis is None:
                    ref = THESIS_ROW.get(method)
                    row.append(f"{tt.implied_final_range(ref, od):.2f}" if ref else "-")
                else:
                    row.append(_thesis(method, thesis, od))
            rows.append(row)
        header = ["method"] + [h for od in ods for h in (f"OD {od:g}", "thesis")]
        parts += [f"### {title}, wooden door", table(header, rows)]
    return parts


def _dither_swing(c: Cells, method: str, od: float) -> tuple[float, float]:
    """Median over seeds of R's swing about its trend in the final state (half its range),
    and of 10 % of the final range."""
    swings, bands = [], []
    for s in c.runs(method, od):
        cols = an.columns(s, c.root, ["time", "sensor.R", "sensor.valid"])
        ok = cols["sensor.valid"] > 0
        t, R = cols["time"][ok], cols["sensor.R"][ok]
        wobble = final_window(R - centred_mean(t, R, DITHER_PERIOD_S))
        swings.append(0.5 * float(wobble.max() - wobble.min()))
        bands.append(0.1 * float(final_window(R).mean()))
    return an.median(swings), an.median(bands)


def _definition(c: Cells) -> tuple[str, str]:
    """Which settling definition the thesis's Table 5.5 follows, argued from our runs."""
    od = TABLE_ODS[-1]
    swing, band = _dither_swing(c, "esc-only", od)
    raw = c.values(SETTLING["raw"], "esc-only", od)
    trend = c.values(SETTLING["trend"], "esc-only", od)
    settled = sum(np.isfinite(raw))
    thesis = tt.TABLE_5_5_SETTLING_S["esc-only"][-1]
    a0 = DitherParams().a0
    if swing > band:
        return "trend", (
            f"**Which definition the thesis follows.** esc-only keeps a constant {a0:g} m "
            f"dither (the robot's ESC-only code). At OD {od:g} its measured R still swings by "
            f"+/-{swing:.2f} m about its trend in the final state (median), more than the 10 % "
            f"band of +/-{band:.2f} m, so raw R settles in {settled} of {len(raw)} seeds "
            f"({an.median_range(raw)} s). The thesis reports {thesis} s: its Table 5.5 follows "
            f"R's trend. We take the trend as R's centred moving mean over one dither period "
            f"({DITHER_PERIOD_S:.1f} s), which gives {an.median_range(trend)} s here, and "
            "report raw R next to it.")
    return "trend", (
        f"**Which definition the thesis follows.** At OD {od:g} esc-only's R swings by "
        f"+/-{swing:.2f} m about its trend, inside the 10 % band (+/-{band:.2f} m), so our "
        "runs cannot tell the two definitions apart; we compare on R's trend (a centred "
        f"moving mean over one dither period, {DITHER_PERIOD_S:.1f} s) and report raw R next "
        "to it.")


def _start_in_band(c: Cells, method: str, od: float) -> int:
    """Runs whose start already lies within 10 % of their final range: no settling evidence."""
    n = 0
    for s in c.runs(method, od):
        cols = an.columns(s, c.root, ["sensor.R", "sensor.valid"])
        R = cols["sensor.R"][cols["sensor.valid"] > 0]
        if len(R) and abs(R[0] - final_window(R).mean()) <= 0.1 * final_window(R).mean():
            n += 1
    return n


def ratio_checks(c: Cells, ods) -> tuple[str, list[Check]]:
    rows, checks = [], []
    for key in ("trend", "raw"):
        for baseline in ("esc-only",) + BASELINES:
            if baseline == "thesis-0.5s":
                continue
            row = [f"{baseline} / model-guided ({key})"]
            for od in ods:
                eo, mg = (c.median(SETTLING[key], m, od) for m in (baseline, "model-guided"))
                ratio = eo / mg if mg > 0 else (np.inf if eo > 0 else np.nan)
                row.append(f"{an.fmt(eo)} / {an.fmt(mg)} = {an.fmt(ratio, '{:.2f}')}")
                if key == "trend" and baseline == "esc-only":
                    checks.append(_ratio_check(c, od, eo, mg, ratio))
            rows.append(row)
    thesis = tt.TABLE_5_5_SETTLING_S
    rows.append(["thesis: ESC-only / model-guided"] + [
        f"{thesis['esc-only'][i]} / {thesis['model-guided'][i]} = "
        f"{thesis['esc-only'][i] / thesis['model-guided'][i]:.1f}"
        for i in (TABLE_ODS.index(od) for od in ods)])
    text = "\n\n".join(["Settling ratio, median over seeds (never settled counts as inf):",
                        table(["ratio"] + [f"OD {od:g}" for od in ods], rows)])
    return text, checks


def _ratio_check(c: Cells, od, eo, mg, ratio) -> Check:
    name = f"model-guided settles >= 2x faster than esc-only (trend), OD {od:g}"
    measured = f"{an.fmt(eo)} s / {an.fmt(mg)} s = {an.fmt(ratio, '{:.2f}')}"
    inside = _start_in_band(c, "model-guided", od)
    if mg == 0 or inside > len(c.runs("model-guided", od)) / 2:
        return Check(name, measured, NO_EVIDENCE,
                     f"{inside} model-guided runs started inside their 10 % band")
    if not np.isfinite(mg):
        return Check(name, measured, NO_EVIDENCE, "model-guided never settles")
    why = ""
    if ratio < 2:
        start = esc_preset("esc-only").esc_start_m
        final = c.median("final_mean_range_m", "esc-only", od)
        approach = an.median([an.switch_time(s, c.root) for s in c.runs("model-guided", od)])
        why = (f"esc-only's estimate starts at {start:g} m (its code), "
               f"{abs(start - final):.2f} m from its final range at this OD; model-guided "
               f"reaches its look-up band at {approach:.1f} s (median)")
    return Check.of(name, measured, bool(ratio >= 2), why)


def _settling_reason(c: Cells, method: str, od: float, ours: float, thesis: float) -> str:
    runs = c.runs(method, od)
    values = c.values(SETTLING["trend"], method, od)
    spread = f"ours spread {an.median_range(values)} s over seeds"
    inside = min(values) <= thesis <= max(values)
    where = "inside" if inside else "outside"
    final = c.median("final_mean_range_m", method, od)
    if method == "esc-only":
        start = esc_preset("esc-only").esc_start_m
        return (f"{spread}, the thesis's {thesis} s {where} it; esc-only's estimate starts at "
                f"{start:g} m (its code), {abs(start - final):.2f} m from its final range, where "
                f"the calibrated plant's cost is {an.expected_cost(od, start):.0f}, and the "
                "thesis gives no start for the carrier")
    approach = an.median([an.switch_time(s, c.root) for s in runs])
    sw = an.median([an.switch_range(s, c.root) for s in runs])
    return (f"{spread}, the thesis's {thesis} s {where} it: the loop reaches its look-up band "
            f"at {approach:.1f} s (median) and its ESC then moves {final - sw:+.2f} m; the "
            "thesis gives no start for the carrier")


def _drift_bound(method: str, slope: float) -> float | None:
    """The deployed law's averaged drift summed over its dither's whole decay, at a cost
    slope (per m): gain a^2 / 2 |dJ/dR| per update (thesis Eq. 2.27), a = a0 exp(-lambda tau)
    with tau advancing one clock step per update. None for a dither that never decays."""
    p = esc_preset("thesis-deployed" if method == "model-guided" else method).esc
    d = p.dither
    if d.decay_rate <= 0.0:
        return None
    total_a2 = d.a0**2 / (1.0 - np.exp(-2.0 * d.decay_rate * p.clock_step))
    return p.gain / 2.0 * abs(slope) * total_a2


def _range_reason(c: Cells, method: str, od: float, ours: float, implied: float) -> str:
    j_ours, j_impl = an.expected_cost(od, ours), an.expected_cost(od, implied)
    slope = (j_impl - j_ours) / (implied - ours) if implied != ours else 0.0
    i51 = float(tt.table_5_1_intensity(od, implied))
    i57 = tt.TABLE_5_7_INTENSITY[method][TABLE_ODS.index(od)]
    mismatch = 100 * (i57 / i51 - 1)
    parts = [f"on the calibrated plant J is {j_ours:.1f} at our {ours:.2f} m and {j_impl:.1f} "
             f"at the implied {implied:.2f} m, dJ/dR = {slope:.1f} per m"]
    drift = _drift_bound(method, slope)
    j_stab = esc_preset("thesis-deployed").esc.J_stab
    if drift is not None and j_ours < j_stab and drift < abs(implied - ours):
        parts.append(f"below J_stab = {j_stab:g} its dither decays, and the deployed law can "
                     f"then drift at most {drift:.2f} m along such a slope")
    finals = c.values("final_mean_range_m", method, od)
    if max(finals) - min(finals) > 2 * RANGE_TOL:
        parts.append(f"our final range spreads from {min(finals):.2f} to {max(finals):.2f} m "
                     "over seeds: the loop has not settled in the run")
    if abs(mismatch) >= 5:
        parts.append(f"the robot measured I = {i57} in its final state where Table 5.1 gives "
                     f"{i51:.0f} at {implied:.2f} m ({mismatch:+.0f} %): its plant was brighter "
                     "than its calibration (thesis 5.4: the ESC compensates a model mismatch)")
    return "; ".join(parts)


def fidelity(c: Cells, ods) -> tuple[str, list[Check]]:
    rows, checks = [], []
    for method in ("model-guided", "esc-only"):
        for od in ods:
            thesis = tt.TABLE_5_5_SETTLING_S[method][TABLE_ODS.index(od)]
            ours = c.median(SETTLING["trend"], method, od)
            ratio = ours / thesis
            ok = 1 / FACTOR <= ratio <= FACTOR
            why = "" if ok else _settling_reason(c, method, od, ours, thesis)
            checks.append(Check.of(f"{method} settling (trend) within {FACTOR}x of Table 5.5, "
                                   f"OD {od:g}", f"{an.fmt(ours)} s vs {thesis} s", ok, why))
            implied = tt.implied_final_range(method, od)
            final = c.median("final_mean_range_m", method, od)
            ok_r = abs(final - implied) <= RANGE_TOL
            why_r = "" if ok_r else _range_reason(c, method, od, final, implied)
            checks.append(Check.of(f"{method} final range within {RANGE_TOL} m of the range "
                                   f"Tables 5.8/5.9 imply, OD {od:g}",
                                   f"{final:.2f} m vs {implied:.2f} m", ok_r, why_r))
            rows.append([method, f"{od:g}", f"{an.fmt(ours)} / {thesis}", f"{ratio:.2f}",
                         f"{final:.2f} / {implied:.2f}", f"{final - implied:+.2f}"])
    text = "\n\n".join([
        "### Fidelity of the deployed method and the robot's ESC-only",
        f"Settling on R's trend within {FACTOR}x of Table 5.5, and final ranges within "
        f"{RANGE_TOL} m of those Tables 5.8 and 5.9 imply (R = sqrt(360 FOV / (3.14 PN)), "
        "Eq. 4.1 as the robot computed it). Medians over seeds; the acceptance table gives "
        "each verdict and, where one fails, the measured reason.",
        table(["method", "OD", "settling (s) ours / thesis", "ratio",
               "final range (m) ours / implied", "difference (m)"], rows)])
    return text, checks


def movement(c: Cells, ods) -> str:
    """How far the ESC moved after it took over, per ESC timing, next to the robot's."""
    rows = []
    for method in ("model-guided", "thesis-0.5s"):
        row = [method]
        for od in ods:
            sw = an.median([an.switch_range(s, c.root) for s in c.runs(method, od)])
            fin = c.median("final_mean_range_m", method, od)
            row.append(f"{sw:.2f} -> {fin:.2f} ({fin - sw:+.2f})")
        rows.append(row)
    lookup = [tt.DEPLOYED_LOOKUP[tt.EI_OF_OD[od]] for od in ods]
    robot, old = esc_preset("thesis-deployed"), esc_preset("thesis-0.5s")
    rows.append(["robot: look-up value -> implied final"] + [
        f"{lu:.2f} -> {tt.implied_final_range('model-guided', od):.2f} "
        f"({tt.implied_final_range('model-guided', od) - lu:+.2f})"
        for lu, od in zip(lookup, ods, strict=True)])
    return "\n\n".join([
        "### How far the deployed ESC moves once it takes over",
        "R when the loop switched to ESC -> final mean R (change), median over seeds. "
        f"`model-guided` runs the robot's ESC once per cost message (every "
        f"{robot.cost_message_scans} scans, {robot.esc.update_period:g} s at 10 Hz, as its "
        "pred.py, twist.py and controllers.py chain them); `thesis-0.5s` is thesis-facts' "
        f"reading, one update every {old.esc.update_period:g} s on a running median.",
        table(["method"] + [f"OD {od:g}" for od in ods], rows)])


def time_to_optimum(c: Cells, ods, targets) -> str:
    rows = [[target, method] + [c.cell("time_to_optimum_s", method, od, target=target)
                                for od in ods]
            for target in targets for method in METHODS]
    return "\n\n".join(["### Time to stay within 0.1 m of the true optimum (s)",
                        table(["target", "method"] + [f"OD {od:g}" for od in ods], rows)])


def _intro(c: Cells, seeds, start: float, ods, key: str) -> str:
    delta0 = esc_preset("thesis-deployed").supervisor.delta0
    gap = min(abs(start - v) for v in tt.DEPLOYED_LOOKUP.values())
    inside = sum(_start_in_band(c, m, od) for m in ("model-guided", "esc-only") for od in ods)
    total = sum(len(c.runs(m, od)) for m in ("model-guided", "esc-only") for od in ods)
    return (f"Seeds {list(seeds)}. The thesis gives no start for Experiment I; every method here "
            f"starts {start:g} m from the target, {gap:.2f} m from the nearest look-up value "
            f"(delta0 = {delta0:g} m), and {inside} of {total} model-guided and esc-only runs at "
            f"the table ODs start inside their final range's 10 % band. Each seed draws a dither "
            "phase, the same for every method (the robot's dither ran on the ROS clock). Cells: "
            "median (min to max) over seeds. The start-range study is "
            f"`scenarios/sweeps/start_range.yaml`. Table 5.5 is compared on R's {key}.")


def section(specs, root: Path, out: Path, seeds, ods, targets) -> tuple[str, list[Check], Cells]:
    c = Cells(specs, root)
    table_ods = [od for od in TABLE_ODS if od in ods]
    start = start_range(specs)
    key, definition = _definition(c) if TABLE_ODS[-1] in ods else ("trend", "")
    ratio_text, ratio = ratio_checks(c, table_ods)
    fid_text, fid = fidelity(c, table_ods)
    parts = ["## 4. Experiment I (thesis 5.3.1)", _intro(c, seeds, start, table_ods, key)]
    parts += _tables(c, METHODS + BASELINES, table_ods, key)
    parts += [definition, ratio_text, fid_text, movement(c, table_ods),
              time_to_optimum(c, ods, targets)]
    for target in targets:
        for method in METHODS:
            panels = [(f"OD {od:g}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                          "esc.R_ref", "ei.EI"]))
                      for od in ods for s in c.runs(method, od, target) if s.seed == seeds[0]]
            name = f"fig5_11_{target}_{method}.png"
            figures.runs(panels, out / name)
            parts.append(f"![{method} on the {target}]({name})")
    return "\n\n".join(p for p in parts if p), ratio + fid, c
