"""Report sections of Experiment I's bands: the identification, Tables 5.5 to 5.9 as bands, the
goal, the consistent starts, the settling reading, the identified plant's effect and, for
each entry outside its band, the unknown that moves it."""

from __future__ import annotations

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, table
from models import identification as idf
from models import thesis_tables as tt
from models.model_guided import esc_preset

GOAL_RANGE_ODS, GOAL_SETTLING_CELLS = 3, 6  # the reproduction's goal: of 4 ODs, of 8 cells


def identification() -> str:
    rows = []
    for od in bd.ODS:
        v = idf.validate(od)
        eo = idf.final_state(idf.IDENTIFICATION_ROWS, od)
        mg = idf.final_state(idf.VALIDATION_ROWS, od)
        rows.append([f"{od:g}", eo.R.fmt("{:.2f}"), v.identified.fmt(), mg.R.fmt("{:.2f}"),
                     v.held_out.fmt(), f"{v.predicted_I.fmt('{:.0f}')} / {v.thesis_I:g}",
                     v.error.fmt("{:+.1%}")])
    misses = [f"{v.od:g}" for v in map(idf.validate, bd.ODS) if not v.identified.overlaps(
        v.held_out)]
    scat = [[m] + [idf.scatter(m, od).fmt("{:.2f}") + ("" if idf.consistent(m, od) else
                                                        " (inconsistent)") for od in bd.ODS]
            for m in bd.ROW]
    lo, hi = idf.PSD_LIMIT_RANGE_M
    return "\n\n".join([
        "### 4.1 The plant, identified from the ESC-only rows",
        "`models/identification.py`. The gain is Table 5.7's ESC-only intensity over Table "
        "5.1's at the range its Tables 5.8 and 5.9 imply, every entry taken as the interval it "
        "was printed to. The model-guided rows are held out: nothing identified depends on "
        "them (`tests/test_identification.py` perturbs them). Validation: the identified gain "
        "times Table 5.1 at the model-guided row's range, against the model-guided row's "
        "Table 5.7 intensity.",
        table(["OD", "ESC-only range (m)", "identified gain", "model-guided range (m)",
               "held-out model-guided gain", "predicted / Table 5.7 I (model-guided)",
               "prediction error"], rows),
        f"The held-out gain lies outside the identified interval at OD "
        f"{', '.join(misses) or 'none'}: the plant of the model-guided runs was not the plant "
        "of the ESC-only runs, to more than the tables' rounding. The bands below use the "
        "identified interval (two strata); the calibrated plant (gain 1) runs beside them.",
        "**Scan noise.** A final state's mean cost minus the cost of its mean features "
        "(Table 5.6 minus J of Tables 5.7 to 5.9) is a scatter >= 0 that sensor noise and the "
        "loop's motion make:",
        table(["row"] + [f"OD {od:g}" for od in bd.ODS], scat),
        f"The ESC-only OD 0.6 row is the only small consistent one; a sensor held still at its "
        f"range, with the driver's steps of 100 and integer mean, stays within its upper bound "
        f"up to a beam intensity noise of {idf.INTENSITY_NOISE_MAX:g} (relative 1-sigma), so "
        f"the bands draw the noise uniformly from 0 to that. The PSD limit is drawn from "
        f"{lo:g} to {hi:g} m (Table 5.2's 20 points to 4.5 m; the LS02A's 5 m), the start from "
        f"{idf.START_RANGE_M[0]:g} to {idf.START_RANGE_M[1]:g} m (the robot's protection "
        "limits, 0.1 m inside), the dither phase uniformly."])


def _counts(runs) -> str:
    n = {(m, od): len(bd.select(runs, m, od)) for m in bd.ROW for od in bd.ODS}
    starts = sorted({r.start for r in runs})
    lo, hi = min(n.values()), max(n.values())
    count = f"{lo}" if lo == hi else f"{lo} to {hi}"
    return (f"{count} runs per cell ({len(starts)} starts from {starts[0]:g} to "
            f"{starts[-1]:g} m" if starts else "no runs (")


def goal(cs: list[bd.Cell], ods) -> list[Check]:
    ranges = [c for c in cs if c.entry.metric == "final_mean_range_m"
              and c.method == "model-guided"]
    settling = [c for c in cs if c.entry.metric == bd.SETTLING[bd.MAIN_SETTLING]]
    n_r, n_s = sum(c.inside for c in ranges), sum(c.inside for c in settling)
    names = (f"model-guided final-range band contains the implied range at >= "
             f"{GOAL_RANGE_ODS} of 4 ODs", f"Table 5.5 inside the settling band over the start "
             f"range in >= {GOAL_SETTLING_CELLS} of 8 cells")
    if len(ods) < len(bd.ODS):
        return [Check(n, f"{k} of {len(c)}", NO_EVIDENCE, "a reduced reproduction: not every "
                      "table OD ran") for n, k, c in zip(names, (n_r, n_s), (ranges, settling),
                                                        strict=True)]
    return [Check.of(names[0], f"{n_r} of {len(ranges)}", n_r >= GOAL_RANGE_ODS,
                     "OUTSIDE at OD " + ", ".join(f"{c.od:g}" for c in ranges if not c.inside)),
            Check.of(names[1], f"{n_s} of {len(settling)}", n_s >= GOAL_SETTLING_CELLS,
                     "OUTSIDE: " + ", ".join(f"{c.method} OD {c.od:g}" for c in settling
                                             if not c.inside))]


def consistent_starts(runs, ods) -> str:
    rows, none = [], []
    for method in bd.ROW:
        for od in ods:
            thesis = idf.printed(tt.TABLE_5_5_SETTLING_S[method][bd.ODS.index(od)])
            metric = bd.SETTLING[bd.MAIN_SETTLING]
            per = bd.start_ranges(runs, method, od, metric)
            ok = bd.consistent_starts(runs, method, od, metric, thesis)
            implied = idf.final_state(method, od).R
            both = bd.consistent_starts(runs, method, od, metric, thesis, also=lambda r, iv=implied:
                                       r.value("final_mean_range_m") in iv)
            if not ok:
                none.append(f"{method} OD {od:g}")
            rows.append([method, f"{od:g}", f"{thesis.mid:g}",
                         " / ".join(f"{b.fmt('{:.0f}')}" for b in per.values()),
                         ", ".join(f"{s:g}" for s in ok) or "none",
                         ", ".join(f"{s:g}" for s in both) or "none"])
    starts = sorted({r.start for r in runs})
    return "\n\n".join([
        "### 4.4 Which starts are consistent with Table 5.5",
        "Settling on R's trend per start (median [10 %, 90 %] over the start's runs; starts "
        + ", ".join(f"{s:g}" for s in starts) + " m). A start is consistent with the entry "
        "when its runs' settling times (min to max over the other unknowns) span the entry "
        "(+/- 0.5 s); the last column asks the same of its runs that also end inside the "
        "range Tables 5.8 and 5.9 imply.",
        table(["method", "OD", "Table 5.5 (s)", "settling per start (s)", "consistent starts",
               "and final range too"], rows),
        "Table 5.5 entries that no start in the range admits: "
        + (", ".join(none) if none else "none") + "."])


def definitions(runs, ods) -> str:
    counts = bd.definition_counts(runs, ods)
    best = max(counts.values())
    winners = [k for k, v in counts.items() if v == best]
    n = len(list(bd.cells(runs, ods, (bd.ENTRIES[0],))))
    verdict = (f"the model's bands hold most Table 5.5 entries under *{winners[0]}* "
               f"({best} of {n})" if len(winners) == 1 else
               f"the readings {', '.join(winners)} tie at {best} of {n} entries: the bands "
               "cannot tell which one the thesis used")
    return "\n\n".join([
        "### 4.5 Which settling reading Table 5.5 follows",
        "Table 5.5 entries inside the model's band under each reading of \"10 % of final "
        "state\" (R itself or its trend, a centred mean over one dither period; from the start "
        "of the run or from the look-up's hand-over to the ESC):",
        table(["reading", "entries inside"], [[k, f"{v} of {n}"] for k, v in counts.items()]),
        f"Computed verdict: {verdict}."])


def gain_effect(runs, ods) -> str:
    rows = []
    for method in bd.ROW:
        for od in ods:
            pr = bd.paired(runs, method, od, "final_mean_range_m")
            pi = bd.paired(runs, method, od, "final_mean_intensity")
            if not pr:
                continue
            ident, cal = (np.array(v) for v in zip(*pr, strict=True))
            d = ident - cal
            di = np.array([a - b for a, b in pi])
            implied = idf.final_state(method, od).R
            inside = [sum(x in implied for x in v) for v in (cal, ident)]
            rows.append([method, f"{od:g}", f"{len(pr)}",
                         f"{np.median(cal):.2f} -> {np.median(ident):.2f}",
                         f"{np.median(d):+.2f} [{d.min():+.2f}, {d.max():+.2f}]",
                         f"{np.median(di):+.0f}", f"{inside[0]} -> {inside[1]}"])
    return "\n\n".join([
        "### 4.6 What the identified plant changes",
        "The same runs (start, seed, phase, noise, PSD limit) on the calibrated plant (gain 1) "
        "and on the identified one: the gain is the only difference. Final range (median, "
        "calibrated -> identified), the paired difference (median [min, max]), the intensity's "
        "paired difference and the runs that end inside the implied range:",
        table(["method", "OD", "pairs", "final range (m)", "paired difference (m)",
               "intensity difference", "runs inside the implied range"], rows)])


def why_outside(runs, cs: list[bd.Cell]) -> str:
    rows = []
    for c in cs:
        if c.inside:
            continue
        sens = bd.sensitivity(runs, c.method, c.od, c.entry.metric)
        if not sens:
            continue
        name, (cut, low, high) = max(sens.items(), key=lambda kv: abs(kv[1][2] - kv[1][1])
                                     if np.isfinite(kv[1][2] - kv[1][1]) else np.inf)
        f = c.entry.fmt
        values = [r.value(c.entry.metric) for r in bd.select(runs, c.method, c.od)]
        reached = sum(v in c.thesis for v in values)
        beyond = (f"{reached} of {len(values)} runs inside it" if reached else
                  f"no run: {an.fmt(min(values), f)} to {an.fmt(max(values), f)}")
        rows.append([c.entry.table.split(":")[0], c.method, f"{c.od:g}",
                     c.thesis.fmt(f) if c.entry.thesis is None else f"{c.thesis.mid:g}",
                     c.band.fmt(f), beyond, name, f"{an.fmt(low, f)} / {an.fmt(high, f)} "
                     f"(split at {cut:.3g})"])
    if not rows:
        return ""
    return "\n\n".join([
        "### 4.7 Why an entry lies outside its band",
        "For each entry outside its band: how many of the cell's runs reach the thesis value "
        "at all (if none, none of the sampled combinations of the unknowns gives it: the runs' "
        "full span is shown), and the unknown that moves the entry most, measured by "
        "splitting the cell's runs at that unknown's median (the metric's median in each "
        "half). Neither is a fitted cause: both are measurements on the band's own runs.",
        table(["table", "method", "OD", "thesis", "model band", "runs that reach it",
               "unknown that moves it most", "median below / above the split"], rows),
        _trapped(runs)])


def _trapped(runs) -> str:
    j_abn = esc_preset("esc-only").esc.J_abn
    parts = []
    for od in bd.ODS:
        rs = bd.select(runs, "esc-only", od)
        trapped = [r for r in rs if r.value("final_mean_esc_cost") > j_abn]
        if trapped:
            parts.append(f"OD {od:g}: {len(trapped)} of {len(rs)} (final range "
                         f"{an.median([r.value('final_mean_range_m') for r in trapped]):.2f} m "
                         "median)")
    if not parts:
        return ""
    return ("**ESC-only runs whose final cost stays above J_abn = "
            f"{j_abn:g}** (not converged): " + "; ".join(parts) + ".")


def ratio_checks(runs, ods) -> tuple[str, list[Check]]:
    """ESC-only over model-guided settling on the same draws; evidence only where the
    ESC-only run converged (final cost below J_abn)."""
    j_abn = esc_preset("esc-only").esc.J_abn
    metric = bd.SETTLING[bd.MAIN_SETTLING]
    rows, checks = [], []
    for od in ods:
        mg = {(r.start, r.seed, r.params["sensor.gain"]): r for r in
              bd.select(runs, "model-guided", od)}
        ratios, trapped = [], 0
        for r in bd.select(runs, "esc-only", od):
            m = mg.get((r.start, r.seed, r.params["sensor.gain"]))
            if m is None:
                continue
            if r.value("final_mean_esc_cost") > j_abn:
                trapped += 1
                continue
            eo, g = r.value(metric), m.value(metric)
            ratios.append(eo / g if g > 0 else (np.inf if eo > 0 else np.nan))
        ratios = [x for x in ratios if x == x]
        thesis = (tt.TABLE_5_5_SETTLING_S["esc-only"][bd.ODS.index(od)]
                  / tt.TABLE_5_5_SETTLING_S["model-guided"][bd.ODS.index(od)])
        b = bd.band(ratios)
        rows.append([f"{od:g}", f"{len(ratios)} ({trapped} not converged)", b.fmt("{:.1f}"),
                     f"{thesis:.1f}"])
        name = f"model-guided settles >= 2x faster than esc-only (paired runs), OD {od:g}"
        if len(ratios) < trapped or not ratios:
            checks.append(Check(name, b.fmt("{:.1f}"), NO_EVIDENCE,
                                f"esc-only did not converge in {trapped} of "
                                f"{trapped + len(ratios)} pairs"))
        else:
            checks.append(Check.of(name, f"median {an.fmt(b.median, '{:.1f}')}",
                                   bool(b.median >= 2),
                                   f"10 to 90 %: {an.fmt(b.lo, '{:.1f}')} to "
                                   f"{an.fmt(b.hi, '{:.1f}')}"))
    return "\n\n".join([
        "### 4.8 Settling ratio, ESC-only over model-guided, on the same draws",
        "Pairs share start, seed, phase, noise, PSD limit and gain; a pair counts only when "
        "its ESC-only run converged.",
        table(["OD", "pairs", "ratio: median [10 %, 90 %]", "thesis"], rows)]), checks


def section(specs, root, ods) -> tuple[str, list[Check]]:
    runs = bd.load(specs, root)
    table_ods = [od for od in bd.ODS if od in ods]
    if not runs or not table_ods:
        return "", []
    cs = bd.cells(runs, table_ods)
    checks = goal(cs, table_ods)
    ratio_text, ratio = ratio_checks(runs, table_ods)
    parts = [identification(),
             "### 4.2 Tables 5.5 to 5.9 as bands",
             f"The `bands` sweep: {_counts(runs)}). Cells: thesis value, the model's median "
             "[10 %, 90 %] over the unknowns on the identified plant, and whether the band "
             "overlaps the interval the thesis value was printed to. Table 5.6 is the mean of "
             "the robot's cost messages (its tuneJ.txt: the median of each 3 scans), Tables 5.7 "
             "to 5.9 the mean of the scans' features, over the last 20 % of each 300 s run. An "
             "ESC-only entry of Tables 5.7 to 5.9 was an identification input: its band is "
             "near the thesis value by construction if the loop ends where the ESC-only robot "
             "ended.",
             bd.band_table(cs, table_ods),
             "### 4.3 The goal",
             checks_text(checks),
             consistent_starts(runs, table_ods), definitions(runs, table_ods),
             gain_effect(runs, table_ods), why_outside(runs, cs), ratio_text]
    return "\n\n".join(p for p in parts if p), checks + ratio


def checks_text(checks: list[Check]) -> str:
    return "\n".join(f"- {c.name}: {c.measured}, **{c.verdict}**"
                     + (f" ({c.reason})" if c.reason else "") for c in checks)
