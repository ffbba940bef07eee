"""Report sections of Experiment I's forecasts: the 48 entries scored, the unknowns conditioned
on the ESC-only rows, the model-guided rows predicted held out, the joint headline, the goal,
and the look-up's EI at the hand-over.

Every sentence here states a number it was computed from, and says what follows only when the
numbers say it.
"""

from __future__ import annotations

import math

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce import forecast as fc
from lidar_esc.reproduce import posterior as po
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, table
from models import identification as idf
from models import thesis_tables as tt

# The goal of issue 36 (the full reproduction, the in-experiment plant).
GOAL_COVERAGE, GOAL_SCORE, GOAL_JOINT = 34, 0.36, 6
# A run meets Table 5.5 when its settling time lies within this share of the entry (chosen:
# the thesis's own settling rule is a 10 % band of the final state; the table shows 10 and
# 30 % beside it), and the final range when it ends inside the range Tables 5.8/5.9 imply.
JOINT_TOLERANCE = 0.2
JOINT_SHOWN = (0.1, 0.2, 0.3)
SETTLING = bd.SETTLING[bd.MAIN_SETTLING]


def summary_line(cs: list[bd.Cell]) -> str:
    s = fc.summarize([c.forecast for c in cs])
    return (f"{s.covered} of {s.n} thesis values inside their [p10, p90] (an honest 80 % band "
            f"holds about {0.8 * s.n:.0f}); {s.inside} INSIDE (also {fc.MIN_IN_PRINTED:.0%} of "
            f"the runs in the printed interval); {s.no_evidence} no evidence (a band reaching "
            f"never); median interval score over the thesis value "
            f"{an.fmt(s.median_score, '{:.2f}')}; PIT histogram (5 bins of 0.2) {s.pit}")


def scores(title: str, cs: list[bd.Cell]) -> str:
    return "\n\n".join([f"**{title}.** " + summary_line(cs) + ".", bd.band_table(cs, bd.ODS)])


def joint(runs: list[bd.Run], ods, weights: dict | None = None, tol: float = JOINT_TOLERANCE
          ) -> dict[tuple[str, float], tuple[int, int, float]]:
    """Per cell: (runs that meet Table 5.5 and the final range together, runs, their weighted
    share)."""
    out = {}
    for method in bd.ROW:
        for od in ods:
            rs = bd.select(runs, method, od)
            y = tt.TABLE_5_5_SETTLING_S[method][bd.ODS.index(od)]
            R = idf.final_state(method, od).R
            ok = np.array([abs(r.value(SETTLING) - y) <= tol * y
                           and r.value("final_mean_range_m") in R for r in rs], dtype=bool)
            w = np.array([1.0 if weights is None else weights[id(r)] for r in rs])
            out[(method, od)] = (int(ok.sum()), len(rs),
                                 float(w[ok].sum() / w.sum()) if w.sum() > 0 else 0.0)
    return out


def joint_section(runs, ods, weights) -> str:
    rows = []
    per = {tol: joint(runs, ods, tol=tol) for tol in JOINT_SHOWN}
    after = joint(runs, ods, weights)
    for (method, od), (_, n, _) in per[JOINT_TOLERANCE].items():
        rows.append([method, f"{od:g}", tt.TABLE_5_5_SETTLING_S[method][bd.ODS.index(od)],
                     idf.final_state(method, od).R.fmt("{:.2f}")]
                    + [f"{per[t][(method, od)][0]} of {n}" for t in JOINT_SHOWN]
                    + [f"{after[(method, od)][2]:.1%}"])
    cells = sum(k > 0 for k, _, _ in per[JOINT_TOLERANCE].values())
    return "\n\n".join([
        "### 4.5 The joint headline: Table 5.5 and the final range in one run",
        f"A run meets Table 5.5 when its settling time lies within {JOINT_TOLERANCE:.0%} of "
        "the entry (10 and 30 % beside it), and the final range when it ends inside the range "
        "Tables 5.8 and 5.9 imply. The last column is the share of the cell's posterior (ESC-"
        "only) or posterior predictive (model-guided) weight on such runs.",
        table(["method", "OD", "Table 5.5 (s)", "implied range (m)"]
              + [f"runs meeting both ({t:.0%})" for t in JOINT_SHOWN]
              + ["weighted share (20 %)"], rows),
        f"{cells} of {len(per[JOINT_TOLERANCE])} cells hold a jointly consistent run."])


def goal(after: list[bd.Cell], runs, ods) -> list[Check]:
    s = fc.summarize([c.forecast for c in after])
    cells = sum(k > 0 for k, _, _ in joint(runs, ods).values())
    eo = fc.summarize([c.forecast for c in after if c.conditioned])
    names = (f"coverage of the 48 entries >= {GOAL_COVERAGE} (ESC-only rows: conditioned on, "
             "partly by construction)",
             f"median interval score over the thesis value <= {GOAL_SCORE:g}",
             f"a jointly consistent run (Table 5.5 within {JOINT_TOLERANCE:.0%} and the final "
             f"range) in >= {GOAL_JOINT} of 8 cells")
    measured = (f"{s.covered} of {s.n} ({eo.covered} of {eo.n} conditioned on)",
                an.fmt(s.median_score, "{:.2f}"), f"{cells} of {2 * len(ods)}")
    if len(ods) < len(bd.ODS):
        return [Check(n, m, NO_EVIDENCE, "a reduced reproduction: not every table OD ran")
                for n, m in zip(names, measured, strict=True)]
    return [Check.of(names[0], measured[0], s.covered >= GOAL_COVERAGE,
                     _outside(after)),
            Check.of(names[1], measured[1], s.median_score <= GOAL_SCORE,
                     _widest(after)),
            Check.of(names[2], measured[2], cells >= GOAL_JOINT,
                     "no run meets both in " + ", ".join(
                         f"{m} OD {od:g}" for (m, od), (k, _, _) in joint(runs, ods).items()
                         if k == 0))]


def _outside(cs: list[bd.Cell]) -> str:
    """How many misses no run reaches at all: no combination of the unknowns, each within its
    documented range, gives that value (a run within the printed interval, or on both sides
    of it)."""
    miss = [c for c in cs if not c.forecast.covered]
    unreached = [c for c in miss if not _reached(c.forecast)]
    return (f"{len(miss)} values outside their band, {len(unreached)} of them reached by no run "
            "of any start, phase, noise, PSD limit or gain in its range (section 4.11 lists "
            "each with the unknown that moves it)")


def _reached(f: fc.Forecast) -> bool:
    v = np.array(f.values)
    return bool(f.share(lambda x: x in f.printed) > 0
                or ((v < f.value).any() and (v > f.value).any()))


def _widest(cs: list[bd.Cell]) -> str:
    worst = sorted(cs, key=lambda c: -c.forecast.score)[:3]
    return "largest: " + ", ".join(f"{c.entry.table.split(':')[0]} {c.method} OD {c.od:g} "
                                   f"{an.fmt(c.forecast.score, '{:.2f}')}" for c in worst)


def conditioning(conds: list[po.Conditioned]) -> str:
    rows = []
    for c in conds:
        for name in po.SHOWN:
            if name == po.R_HAT0:
                prior, post = po.r_hat0_shares(c)
                rows.append([f"{c.od:g}", name, f"2 m: {prior:.0%}, measured: {1 - prior:.0%}",
                             f"2 m: {post:.0%}, measured: {1 - post:.0%}"])
                continue
            x = [r.unknown(name) for r in c.esc_only]
            f = po.shares if name in po.DISCRETE else po.summary
            rows.append([f"{c.od:g}", name, f(x), f(x, c.w)])
    ess = "; ".join(f"OD {c.od:g}: {c.ess:.1f} of {len(c.esc_only)}" for c in conds)
    return "\n\n".join([
        "### 4.3 The unknowns conditioned on the ESC-only rows",
        "Step 1 (`lidar_esc/reproduce/posterior.py`) sees the ESC-only rows of Tables 5.5 to "
        "5.9 at one OD and nothing else: approximate Bayesian computation over the band runs, "
        f"a Gaussian kernel on each run's distance to those five entries, its tolerance the "
        f"{po.TOLERANCE_QUANTILE:.0%} quantile of the cell's distances, what no run reaches "
        "taken as the model's own error at that entry. Effective runs after weighting: "
        f"{ess}. Each unknown's prior (the sweep's draws) against its posterior: mean "
        "[p10, p90], or the share of each value. Prior sources: the start, the robot's "
        "protection limits 0.1 m inside (twist.py); the dither phase, uniform (the ROS clock); "
        f"the noise, 0 to {idf.INTENSITY_NOISE_MAX:g} (the ESC-only OD 0.6 scatter); the PSD "
        f"limit, {idf.PSD_LIMIT_RANGE_M[0]:g} to {idf.PSD_LIMIT_RANGE_M[1]:g} m (Table 5.2, the "
        "LS02A's 5 m); the gain, the identified interval (two strata); R_hat0, 2 m "
        "(ESC_only/controllers.py line 104, saving to data/OD13/) at OD 1.3, 2 m or the "
        "measured range (that line's commented-out alternative) at the other ODs, half each.",
        table(["OD", "unknown", "prior", "posterior"], rows)])


def held_out(prior: list[bd.Cell], after: dict[str, list[bd.Cell]],
             conds: list[po.Conditioned]) -> str:
    rows = []
    mg_prior = [c for c in prior if c.method == "model-guided"]
    for c in mg_prior:
        row = [c.entry.table.split(":")[0], f"{c.od:g}", bd.thesis_text(c.entry, c.method, c.od),
               f"{c.band.fmt(c.entry.fmt)} {_mark(c)}"]
        for hyp in po.HYPOTHESES:
            a = next(x for x in after[hyp] if x.entry is c.entry and x.method == c.method
                     and x.od == c.od)
            row.append(f"{a.band.fmt(c.entry.fmt)} {_mark(a)}")
        rows.append(row)
    lines = [f"- prior: {summary_line(mg_prior)}"]
    for hyp, cs in after.items():
        lines.append(f"- predicted, {hyp}: "
                     + summary_line([c for c in cs if c.method == "model-guided"]))
    ess = "; ".join(f"OD {c.od:g}: " + ", ".join(f"{h} {fc.effective_size(v):.1f}"
                                                  for h, v in c.v.items()) for c in conds)
    best = min(after, key=lambda h: fc.summarize([c.forecast for c in after[h]
                                                  if c.method == "model-guided"]).median_score)
    return "\n\n".join([
        "### 4.4 The model-guided rows, held out and predicted",
        "Step 2 sees step 1's weights and never a model-guided number: a model-guided run "
        "weighs the posterior-over-prior density ratio of the unknowns it shares with the "
        "ESC-only runs (the sensor's noise and PSD limit; the start too if both experiments "
        "started each OD from the same place). Its gain has its own prior, the session ratio "
        "of 4.1. Effective runs: " + ess + ". Cells: band (median [p10, p90]), then whether "
        "the thesis value lies in [p10, p90] and the interval score over it.",
        table(["table", "OD", "thesis", "prior band"] + [f"predicted: {h}" for h in
                                                         po.HYPOTHESES], rows),
        "\n".join(lines),
        f"The lower median interval score of the two hypotheses is {best}'s."])


def _mark(c: bd.Cell) -> str:
    f = c.forecast
    return "(never)" if f.never else f"({'in' if f.covered else 'out'}, " \
                                     f"{an.fmt(f.score, '{:.2f}')})"


def ei_split(runs: list[bd.Run], weights: dict, od: float = 0.6) -> tuple[str, list[Check]]:
    """Item 4: the runs split by the EI the look-up aimed at when it handed over, and the EI1
    hypothesis at OD 0.6 as a prediction."""
    rs = bd.select(runs, "model-guided", od)
    if not rs:
        return "", []
    R = idf.final_state("model-guided", od).R
    groups = sorted({int(r.value("handover_ei")) for r in rs
                     if math.isfinite(r.value("handover_ei"))})
    rows = []
    for ei in groups:
        g = [r for r in rs if r.value("handover_ei") == ei]
        w = [weights[id(r)] for r in g]
        cs = []
        for e in bd.ENTRIES:
            f = fc.Forecast.of([r.value(e.metric) for r in g], bd.thesis_value(
                e, "model-guided", od), bd.thesis_interval(e, "model-guided", od), w)
            cs.append(f)
        rows.append([f"EI{ei} ({tt.DEPLOYED_LOOKUP[ei]:g} m)", f"{len(g)} of {len(rs)}",
                     f"{sum(w) / sum(weights[id(r)] for r in rs):.0%}",
                     an.median_range([r.value("handover_range_m") for r in g], "{:.2f}")]
                    + [f"{_q(f, e)} {'in' if f.covered else 'out'}" for f, e in
                       zip(cs, bd.ENTRIES, strict=True)])
    in_range = [r for r in rs if r.value("final_mean_range_m") in R]
    ei1 = [r for r in in_range if r.value("handover_ei") == 1]
    ei1_runs = [r for r in rs if r.value("handover_ei") == 1]
    others = [e for e in bd.ENTRIES if e.metric != "final_mean_range_m"]
    held = [fc.Forecast.of([r.value(e.metric) for r in ei1_runs], bd.thesis_value(
        e, "model-guided", od), bd.thesis_interval(e, "model-guided", od),
        [weights[id(r)] for r in ei1_runs]) for e in others] if ei1_runs else []
    covered = sum(f.covered for f in held)
    name = (f"EI1 hypothesis at OD {od:g}: the runs ending in the implied range {R.fmt('{:.2f}')}"
            " handed over under EI1, and the EI1 runs' bands hold the other OD 0.6 entries")
    if not in_range or not held:
        check = Check(name, f"{len(in_range)} runs in the range; {len(ei1_runs)} EI1 runs",
                      NO_EVIDENCE, "no run ends in the implied range or none hands over "
                      "under EI1")
    else:
        share = len(ei1) / len(in_range)
        ok = share > 0.5 and covered > len(held) / 2
        check = Check.of(name, f"{len(ei1)} of {len(in_range)} in-range runs under EI1; EI1 "
                         f"bands hold {covered} of {len(held)} other entries", ok,
                         "the in-range runs are not mostly EI1's, or the EI1 bands miss most "
                         "other entries")
    header = ["EI at the hand-over (look-up)", "runs", "predictive weight",
              "hand-over range (m)"] + [e.table.split(":")[0] for e in bd.ENTRIES]
    return "\n\n".join([
        f"### 4.6 The model-guided runs at OD {od:g} split by the EI at the hand-over",
        f"Prediction (stated before the split): the thesis's OD {od:g} final range "
        f"{R.fmt('{:.2f}')} m is EI1's look-up value less delta0 ({tt.DEPLOYED_LOOKUP[1]:g} - "
        "0.4 m), where the robot's network labels a scan at OD 0.6 as EI1; so the runs that "
        "end there handed over under EI1, and the EI1 runs' bands hold the row's other "
        "entries. Each group's bands (median [p10, p90], weighted by the predictive weights; "
        "in/out: the thesis value in [p10, p90]):",
        table(header, rows),
        f"Measured: {check.measured}; verdict {check.verdict}."]), [check]


def _q(f: fc.Forecast, e: bd.Entry) -> str:
    med, lo, hi = f.quantiles
    return f"{an.fmt(med, e.fmt)} [{an.fmt(lo, e.fmt)}, {an.fmt(hi, e.fmt)}]"
