"""Report sections of Experiment I's bands: the identification, Tables 5.5 to 5.9 as
forecasts before and after conditioning (``held_out``), the consistent starts, the settling
reading, the plant's effect, why an entry lies outside, and the settling ratio."""

from __future__ import annotations

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce import forecast as fc
from lidar_esc.reproduce import held_out as ho
from lidar_esc.reproduce import posterior as po
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, table
from models import identification as idf
from models import thesis_tables as tt
from models.model_guided import esc_preset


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
    moved = (f"The held-out gain lies outside the identified interval at OD {', '.join(misses)}"
             ": at those ODs the plant of the model-guided runs was not the plant of the "
             "ESC-only runs, to more than the tables' rounding." if misses else
             "The held-out gain lies inside the identified interval at every OD: the tables' "
             "rounding allows one plant for both experiments.")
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
        moved, session(),
        "**Scan noise.** A final state's mean cost minus the cost of its mean features "
        "(Table 5.6 minus J of Tables 5.7 to 5.9) is a scatter >= 0 that sensor noise and the "
        "loop's motion make:",
        table(["row"] + [f"OD {od:g}" for od in bd.ODS], scat),
        _noise_row() + f" A sensor held still at the OD 0.6 row's range, with the driver's "
        f"steps of 100 and integer mean, stays within its upper bound up to a beam intensity "
        f"noise of {idf.INTENSITY_NOISE_MAX:g} (relative 1-sigma), so the bands draw the noise "
        f"uniformly from 0 to that. The PSD limit is drawn from "
        f"{lo:g} to {hi:g} m (Table 5.2's 20 points to 4.5 m; the LS02A's 5 m), the start from "
        f"{idf.START_RANGE_M[0]:g} to {idf.START_RANGE_M[1]:g} m (the robot's protection "
        "limits, 0.1 m inside), the dither phase uniformly."])


def _noise_row() -> str:
    """Which ESC-only rows bound the noise: the consistent ones, the smallest bound first."""
    rows = {od: idf.scatter(idf.IDENTIFICATION_ROWS, od) for od in bd.ODS
            if idf.consistent(idf.IDENTIFICATION_ROWS, od)}
    if not rows:
        return "No ESC-only row is consistent, so none bounds the noise."
    od = min(rows, key=lambda o: rows[o].hi)
    others = [f"OD {o:g} ({rows[o].hi:.1f})" for o in rows if o != od]
    return (f"Of the consistent ESC-only rows, OD {od:g}'s bound is the smallest "
            f"({rows[od].hi:.2f})" + (f"; the others': {', '.join(others)}." if others
                                       else "; it is the only one."))


def session() -> str:
    """The session ratio between the experiments and the model-guided gain prior it gives,
    leave-one-OD-out and pooled, validated on the held-out gain."""
    rows, held = [], 0
    for od in bd.ODS:
        r = idf.session_ratio(od)
        loo, pooled = idf.model_guided_gain(od), idf.model_guided_gain(od, pooled=True)
        h = idf.validate(od).held_out
        inside = loo.lo <= h.mid <= loo.hi
        held += inside
        rows.append([f"{od:g}", r.fmt(), f"{r.mid - 1:+.1%}", loo.fmt(), "yes" if inside else
                     "no", pooled.fmt(), "yes" if pooled.lo <= h.mid <= pooled.hi else "no"])
    sees = table(["number", "the rows it sees"], [[k, v] for k, v in idf.SEES.items()])
    return "\n\n".join([
        "**Between the experiments.** The session ratio r is the model-guided row's gain over "
        "the ESC-only row's (`models.identification.session_ratio`). The model-guided runs' "
        "gain prior at an OD is the identified gain times 1 -/+ the largest |r - 1| of the "
        "*other* three ODs (leave-one-OD-out, at each ratio's middle; the sign is unknown); "
        "pooled over all four ODs it sees the predicted OD's own row, so its column holds that "
        "row by construction.",
        table(["OD", "session ratio r", "r - 1 (middle)", "model-guided gain prior "
               "(leave-one-OD-out)", "held-out gain inside", "pooled prior",
               "inside (pooled: by construction)"], rows),
        f"Leave-one-OD-out, the held-out model-guided gain (its middle) lies inside the prior "
        f"at {held} of {len(bd.ODS)} ODs.", sees])


def _counts(runs) -> str:
    n = {(m, od): len(bd.select(runs, m, od)) for m in bd.ROW for od in bd.ODS}
    starts = sorted({r.start for r in runs})
    lo, hi = min(n.values()), max(n.values())
    count = f"{lo}" if lo == hi else f"{lo} to {hi}"
    return (f"{count} runs per cell ({len(starts)} starts from {starts[0]:g} to "
            f"{starts[-1]:g} m" if starts else "no runs (")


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
        "### 4.8 Which starts are consistent with Table 5.5",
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
        "### 4.9 Which settling reading Table 5.5 follows",
        "Table 5.5 entries inside the model's band under each reading of \"10 % of final "
        "state\" (R itself or its trend, a centred mean over one dither period; from the start "
        "of the run or from the look-up's hand-over to the ESC):",
        table(["reading", "entries inside"], [[k, f"{v} of {n}"] for k, v in counts.items()]),
        f"Computed verdict: {verdict}."])


def gain_effect(runs, ods) -> str:
    rows = []
    for method in bd.ROW:
        for od in ods:
            pr = [p for p in bd.paired(runs, method, od, "final_mean_range_m")
                  if np.isfinite(p).all()]  # a run that ended without a return: no range
            pi = [p for p in bd.paired(runs, method, od, "final_mean_intensity")
                  if np.isfinite(p).all()]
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
        "### 4.10 What the in-experiment plant changes",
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
        "### 4.11 Why an entry lies outside its band",
        "For each entry outside its band: how many of the cell's runs reach the thesis value "
        "at all (if none, none of the sampled combinations of the unknowns gives it: the runs' "
        "full span is shown), and the unknown that moves the entry most, measured by "
        "splitting the cell's runs at that unknown's median (the metric's median in each "
        "half). Neither is a fitted cause: both are measurements on the band's own runs.",
        table(["table", "method", "OD", "thesis", "model band", "runs that reach it",
               "unknown that moves it most", "median below / above the split"], rows),
        _trapped(runs), lost(runs, bd.ODS)])


def lost(runs, ods) -> str:
    """The runs that end without a return: the carrier passed the PSD limit and, as the
    robot's code does, drove on with its last command (models.speed_controller)."""
    rows = []
    for method in bd.ROW:
        for od in ods:
            rs = bd.select(runs, method, od)
            gone = [r for r in rs if not np.isfinite(r.value("final_mean_intensity"))]
            if not gone:
                continue
            psd = np.array([r.unknown("PSD limit (m)") for r in rs])
            lim = np.array([r.unknown("PSD limit (m)") for r in gone])
            rows.append([method, f"{od:g}", f"{len(gone)} of {len(rs)}",
                         f"{np.median(lim):.2f} / {np.median(psd):.2f}",
                         f"{np.mean(lim < 4.8):.0%}"])
    if not rows:
        return ""
    lo, hi = _pn_cliff()
    a0 = esc_preset("esc-only").esc.dither.a0
    return "\n\n".join([
        "**Runs that end without a return.** The carrier passed the PSD limit (every beam "
        "beyond it at once: the outer beams lie only 1.4 % farther than the central one) and, "
        "as the robot's nodes do with no return, went on with its last command. Per cell: "
        "how many, their PSD limit's median against the cell's, and the share of them whose "
        "limit lies below the 4.8 m protection limit (which then never engages):",
        table(["method", "OD", "runs", "PSD limit: lost / all (m)", "lost with a limit < "
               "4.8 m"], rows),
        f"Measured on the model: at OD 0 and a PSD limit of {PN_CLIFF_LIMIT:g} m the expected "
        f"PN falls from 19.5 to 1.5 between {lo:.2f} and {hi:.2f} m from the target "
        f"({hi - lo:.2f} m, against the ESC-only dither's {a0:g} m), so the cost's PN term "
        "turns a loop back only within that cliff. The robot's OD 0 rows kept 18 to 19 points "
        "at 4.5 to 4.75 m (Table 5.8) with that dither and were not lost."])


PN_CLIFF_LIMIT = 4.7  # m, a PSD limit inside its documented range


def _pn_cliff() -> tuple[float, float]:
    """Where the noise-free PN at OD 0 passes 19.5 and 1.5 as the target recedes."""
    from dataclasses import replace

    from models.environment import Environment
    from models.optimum import expected_features
    from models.sensor import LidarSensor, SensorParams

    sensor = LidarSensor(replace(SensorParams(), psd_range_limit_m=PN_CLIFF_LIMIT))
    env = Environment.wall(10.0, od=0.0)
    Ds = np.arange(4.4, 4.9, 0.005)
    pn = np.array([expected_features(sensor, float(D), env).PN for D in Ds])
    return float(Ds[np.argmax(pn < 19.5)]), float(Ds[np.argmax(pn < 1.5)])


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


def ratio_checks(runs, ods, weights: dict) -> tuple[str, list[Check]]:
    """The share of (ESC-only, model-guided) pairs on one start and seed whose settling ratio
    is at least 2, with its 90 % interval, weighted by both runs' weights; a pair counts only
    when its ESC-only run converged (final cost below J_abn)."""
    j_abn = esc_preset("esc-only").esc.J_abn
    metric = bd.SETTLING[bd.MAIN_SETTLING]
    rows, checks = [], []
    for od in ods:
        mg = bd.select(runs, "model-guided", od)
        hits, w, trapped, n = [], [], 0, 0
        for r in bd.select(runs, "esc-only", od):
            partners = [m for m in mg if (m.start, m.seed) == (r.start, r.seed)]
            n += len(partners)
            if r.value("final_mean_esc_cost") > j_abn:
                trapped += len(partners)
                continue
            for m in partners:
                eo, g = r.value(metric), m.value(metric)
                hits.append(eo >= 2 * g and np.isfinite(eo))
                w.append(weights[id(r)] * weights[id(m)])
        thesis = (tt.TABLE_5_5_SETTLING_S["esc-only"][bd.ODS.index(od)]
                  / tt.TABLE_5_5_SETTLING_S["model-guided"][bd.ODS.index(od)])
        name = f"model-guided settles >= 2x faster than esc-only (paired runs), OD {od:g}"
        w = np.array(w)
        if not len(w) or w.sum() <= 0:
            checks.append(Check(name, "no converged pair", NO_EVIDENCE,
                                f"esc-only did not converge in {trapped} of {n} pairs"))
            rows.append([f"{od:g}", f"0 ({trapped} not converged)", "-", f"{thesis:.1f}"])
            continue
        share = float(w[np.array(hits)].sum() / w.sum())
        lo, hi = fc.wilson(share, fc.effective_size(w))
        measured = f"{share:.0%} of pairs [{lo:.0%}, {hi:.0%}]"
        rows.append([f"{od:g}", f"{len(w)} ({trapped} not converged), {fc.effective_size(w):.0f}"
                     " effective", measured, f"{thesis:.1f}"])
        if lo > 0.5 or hi < 0.5:
            checks.append(Check.of(name, measured, lo > 0.5,
                                   "most pairs are not 2x apart (the interval lies below 50 %)"))
        else:
            checks.append(Check(name, measured, NO_EVIDENCE,
                                "the share's 90 % interval holds 50 %"))
    return "\n\n".join([
        "### 4.12 Settling ratio, ESC-only over model-guided, on the same start and seed",
        "Each ESC-only run paired with each model-guided run of its start and seed, weighted "
        "by the posterior and the predictive weight; a pair counts only when its ESC-only run "
        "converged. The share of pairs at least 2x apart with its 90 % (Wilson) interval over "
        "the effective number of pairs: PASS when the interval lies above one half, FAIL below, "
        "no evidence when it holds one half.",
        table(["OD", "pairs", "share >= 2x [90 %]", "thesis ratio"], rows)]), checks


def section(specs, root, ods) -> tuple[str, list[Check]]:
    runs = bd.load(specs, root)
    table_ods = [od for od in bd.ODS if od in ods]
    if not runs or not table_ods:
        return "", []
    prior = bd.cells(runs, table_ods)
    conds = [po.condition(runs, od) for od in table_ods]
    after = {h: bd.cells(runs, table_ods, weights=po.weights(conds, h))
             for h in po.HYPOTHESES}
    weights = po.weights(conds)
    checks = ho.goal(after[po.MAIN], runs, table_ods)
    ratio_text, ratio = ratio_checks(runs, table_ods, weights)
    ei_text, ei = ho.ei_split(runs, weights) if 0.6 in table_ods else ("", [])
    parts = [identification(),
             "### 4.2 Tables 5.5 to 5.9 as forecasts: the prior bands",
             f"The `bands` sweeps: {_counts(runs)}). Table 5.6 is the mean of the robot's cost "
             "messages (its tuneJ.txt: the median of each 3 scans), Tables 5.7 to 5.9 the mean "
             "of the scans' features, over the last 20 % of each 300 s run. Each band is "
             "scored as a forecast (`lidar_esc/reproduce/forecast.py`): the thesis value in "
             "[p10, p90] or not, the interval score (width plus 10 times the miss, over the "
             "thesis value), the share of runs in the printed interval; INSIDE needs the "
             f"first and {fc.MIN_IN_PRINTED:.0%} of the second, and a band reaching never is no "
             "evidence. An ESC-only entry of Tables 5.7 to 5.9 was an identification input.",
             ho.scores("Before conditioning", prior),
             ho.conditioning(conds), ho.held_out(prior, after, conds),
             ho.joint_section(runs, table_ods, weights), ei_text,
             "### 4.7 After: the 48 entries and the goal",
             ho.scores(f"After (ESC-only: the posterior, conditioned on these very rows; "
                       f"model-guided: predicted, held out, {po.MAIN})", after[po.MAIN]),
             checks_text(checks),
             consistent_starts(runs, table_ods), definitions(runs, table_ods),
             gain_effect(runs, table_ods), why_outside(runs, after[po.MAIN]), ratio_text]
    return "\n\n".join(p for p in parts if p), checks + ei + ratio


def checks_text(checks: list[Check]) -> str:
    return "\n".join(f"- {c.name}: {c.measured}, **{c.verdict}**"
                     + (f" ({c.reason})" if c.reason else "") for c in checks)
