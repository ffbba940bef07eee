"""Build reports/chapter5/report.md: every chapter 5 experiment next to the thesis's numbers.

Every figure in the report's prose is computed from the runs or the models it describes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from lidar_esc.offline_report import door_sweep, offline_table
from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import experiment1, experiment2, figures, improved_goal, mismatch
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, checks_table, table
from lidar_esc.reproduce.runs import (
    METHODS,
    ODS,
    TARGETS,
    RunsFailedError,
    check_selection,
    execute,
    failure,
    run_matrix,
)
from models import thesis_tables as tt
from models.calibration import check_od, table_5_1_monotone
from models.ei_classifier import DEFAULT_WEIGHTS, THESIS_WEIGHTS, MLPWeights
from models.ei_training import TRAINING_TARGETS, collect_dataset, vote_accuracy
from models.environment import Environment
from models.offline import fitted_model, power2

TABLE_ODS = tt.TABLE_5_5_ODS
POWER2_TOL, PN_TOL = 0.01, 1.5  # calibration: refit RMS where Table 5.1 is monotone; PN RMS
GOAL_NAMES = ("coverage of the 48 entries", "median interval score", "a jointly consistent")
PN_VACUOUS = (1.0, 19.5)  # a model PN range holding both admits any PN the table prints there


def data_fitting(out: Path) -> tuple[str, list[Check]]:
    intensity, pn, rows = {}, {}, []
    for od in ODS:
        R, I, PN = door_sweep(od, seed=0)
        model, p, pnfit = fitted_model(R, I, PN)
        a, b, c = tt.TABLE_5_1[od]
        rows.append([f"{od:g}", f"{p[0]:.1f} / {a}", f"{p[1]:.3f} / {b}", f"{p[2]:.1f} / {c}",
                     f"{pnfit.break_m:.2f} / {tt.TABLE_5_2[od]['break']}",
                     "-" if pnfit.tail is None else " ".join(f"{v:.3g}" for v in pnfit.tail)])
        intensity[od] = {"R": R, "I": I, "fit": lambda r, p=p: power2(r, *p),
                         "thesis": lambda r, od=od: tt.table_5_1_intensity(od, r)}
        pn[od] = {"R": R, "PN": PN, "fit": pnfit,
                  "thesis": lambda r, od=od: np.nan_to_num(tt.table_5_2_pn(od, r), nan=20.0)}
    figures.fits(intensity, out / "fig5_7_intensity.png", "I")
    figures.fits(pn, out / "fig5_8_pn.png", "PN")
    checks_od = [check_od(od) for od in ODS]
    fit_rows = [[f"{c.od:g}", f"{c.power2_rms_rel:.2%}", f"{c.power2_rms_rel_monotone:.2%}",
                 f"{c.pn_rms:.2f}"] for c in checks_od]
    # Both are calibration reproducing its inputs: the detector response is Table 5.1, the
    # threshold and fading were fitted to Table 5.2. They can fail only through the noise, the
    # driver's arithmetic or the selection of returns, so their PASS says only that.
    checks = [Check.of(f"Power2 refit within {POWER2_TOL:.0%} RMS of Table 5.1 where it is "
                       f"monotone, OD {c.od:g} (its calibration input: by construction, up to "
                       "noise and arithmetic)", f"{c.power2_rms_rel_monotone:.2%}",
                       c.power2_rms_rel_monotone < POWER2_TOL,
                       f"{c.power2_rms_rel:.2%} over the whole range")
              for c in checks_od]
    checks += [Check.of(f"PN within {PN_TOL} points RMS of Table 5.2, OD {c.od:g} (fitted to "
                        "it: by construction, up to noise)", f"{c.pn_rms:.2f}",
                        c.pn_rms < PN_TOL, "the fitted detection law (threshold and fading) "
                        "misses this OD's tail") for c in checks_od]
    pn_text, pn_checks = pn_beyond_table_5_2()
    checks += pn_checks
    worst = max(checks_od, key=lambda c: c.power2_rms_rel)
    R = np.linspace(0.5, 4.9, 441)
    crossing = float(R[~table_5_1_monotone(R)].max()) if (~table_5_1_monotone(R)).any() else 0
    gap = max(float(np.max(tt.table_5_1_intensity(hi, R) / tt.table_5_1_intensity(lo, R) - 1))
              for lo, hi in zip(ODS, ODS[1:], strict=False))
    return "\n\n".join([
        "## 1. Data fitting (thesis 5.2)",
        "`collect` sweeps on the wooden door, 0.5 m out to where returns vanish (seed 0). "
        "Fitted value / thesis value:",
        table(["OD", "a", "b", "c", "PN break (m)", "PN tail (fit)"], rows),
        "Fit quality against the thesis's curves (seed 11, as `lidar-esc check-sensor`). "
        + (f"Below {crossing:.2f} m two of Table 5.1's curves cross (a stronger filter up to "
           f"{gap:.1%} brighter); the sensor's response is monotone in the signal, so there "
           "it meets them halfway. " if crossing > 0 else
           "Table 5.1's curves do not cross from 0.5 to 4.9 m. ")
        + f"The refit over the whole range is worst at OD {worst.od:g} "
        f"({worst.power2_rms_rel:.2%}).",
        table(["OD", "Power2 vs Table 5.1 (RMS)", "where Table 5.1 is monotone",
               "PN vs Table 5.2 (RMS points)"], fit_rows), pn_text,
        "![intensity fits](fig5_7_intensity.png)\n\n![PN fits](fig5_8_pn.png)"]), checks


def pn_beyond_table_5_2() -> tuple[str, list[Check]]:
    """The model's PN where Table 5.2 stops (4.5 m), against the robot's in-experiment PN of
    Table 5.8 at the ranges it implies, over the PSD limit's documented range."""
    from dataclasses import replace

    from models.identification import PSD_LIMIT_RANGE_M, final_state
    from models.optimum import expected_features
    from models.sensor import LidarSensor, SensorParams

    rows, checks = [], []
    limits = np.linspace(*PSD_LIMIT_RANGE_M, 12)
    for method in ("model-guided", "esc-only"):
        for od in TABLE_ODS:
            state = final_state(method, od)
            if state.R.hi <= 4.5:
                continue
            env = Environment.wall(10.0, od=od)
            per_limit = {}
            for L in limits:
                sensor = LidarSensor(replace(SensorParams(), psd_range_limit_m=float(L)))
                k = float(np.mean(1.0 / np.cos(sensor.params.beam_angles())))
                per_limit[float(L)] = [expected_features(sensor, R / k, env).PN
                                       for R in (state.R.lo, state.R.hi)]
            pns = [pn for v in per_limit.values() for pn in v]
            lo, hi = min(pns), max(pns)
            fits = [L for L, v in per_limit.items()
                    if min(v) <= state.PN.hi and state.PN.lo <= max(v)]
            ok = bool(fits)
            thesis = tt.TABLE_5_8_PN[method][TABLE_ODS.index(od)]
            where = f"{min(fits):.2f} to {max(fits):.2f}" if fits else "none"
            # A range that gives every PN the table could print there cannot fail.
            vacuous = lo <= PN_VACUOUS[0] and hi >= PN_VACUOUS[1]
            rows.append([method, f"{od:g}", state.R.fmt("{:.2f}"), f"{thesis}",
                         f"{lo:.1f} to {hi:.1f}", where, NO_EVIDENCE if vacuous else
                         "INSIDE" if ok else "OUTSIDE"])
            name = f"PN beyond 4.5 m within reach of Table 5.8, {method} OD {od:g}"
            measured = f"PSD limits {where} m give {thesis}"
            checks.append(Check(name, measured, NO_EVIDENCE, f"the PSD limit's range gives any "
                                f"PN from {lo:.1f} to {hi:.1f} there: it cannot fail (section "
                                "4.4 forecasts the held-out PN instead)") if vacuous else
                          Check.of(name, measured, ok,
                                   "no PSD limit in its documented range gives that PN"))
    text = "\n\n".join([
        "**PN beyond Table 5.2's 4.5 m.** Table 5.2 stops at 4.5 m; the robot's final states "
        "(Tables 5.8 and 5.9) lie beyond it at OD 0. The noise-free model's PN at those "
        f"ranges, over the PSD limit's documented range ({PSD_LIMIT_RANGE_M[0]:g} to "
        f"{PSD_LIMIT_RANGE_M[1]:g} m):",
        table(["method", "OD", "implied range (m)", "Table 5.8 PN", "model PN",
               "PSD limits that give it (m)", "verdict"], rows),
        f"A row whose model PN spans {PN_VACUOUS[0]:g} to {PN_VACUOUS[1]:g} or more admits "
        "every value Table 5.8 could print there, so it is no evidence either way; the "
        "PSD limit conditioned on the ESC-only rows forecasts the model-guided PN in 4.4."])
    return text, checks


def offline() -> str:
    parts = ["## 2. Off-line optimum (Table 5.4)",
             "R_hat* in metres on [0.5, 4.7] m; per EI the nearer of its ODs' optima "
             "(Table 5.4's rule)."]
    rows, diffs, ei1 = [], {}, {}
    for models in ("thesis", "fitted"):
        for cost in ("eq5.1", "deployed"):
            t = offline_table(models, cost)
            per_ei = {int(k): v["R_hat_m"] for k, v in t["per_ei"].items()}
            rows.append([f"{models} curves, {cost}"]
                        + [f"{per_ei[e]:.2f}" for e in (1, 2, 3, 4)]
                        + [f"{t['rows'][str(od)]['R_hat_m']:.2f}" for od in ODS])
            diffs[(models, cost)] = max(abs(per_ei[e] - tt.TABLE_5_4_PER_EI[e]) for e in (2, 3, 4))
            ei1[(models, cost)] = per_ei[1]
    rows.append(["thesis Table 5.4"] + [f"{tt.TABLE_5_4_PER_EI[e]}" for e in (1, 2, 3, 4)]
                + [f"{tt.TABLE_5_4_PER_OD[od]}" for od in ODS])
    parts.append(table(["source", "EI1", "EI2", "EI3", "EI4"] + [f"OD {od:g}" for od in ODS],
                       rows))
    best = min(diffs, key=diffs.get)
    eq = diffs[("thesis", "eq5.1")]
    per_od = offline_table(*best)["rows"]
    worst_od = max(ODS, key=lambda od: abs(per_od[str(od)]["R_hat_m"] - tt.TABLE_5_4_PER_OD[od]))
    w = per_od[str(worst_od)]["R_hat_m"]
    parts.append(
        f"**Which preset reproduces Table 5.4:** the `{best[1]}` cost: its EI2 to EI4 values "
        f"differ from Table 5.4 by at most {diffs[best]:.2f} m ({best[0]} curves); Eq. 5.1 on "
        f"the thesis's curves by up to {eq:.2f} m. Table 5.4's EI1 value, "
        f"{tt.TABLE_5_4_PER_EI[1]:g} m, lies beyond the 4.7 m protection limit; "
        + (f"every preset gives {min(ei1.values()):.2f} m there."
           if max(ei1.values()) == min(ei1.values())
           else f"the presets give {min(ei1.values()):.2f} to {max(ei1.values()):.2f} m there.")
        + f" Per OD the `{best[1]}` cost on the {best[0]} curves misses Table 5.4 most at OD "
        f"{worst_od:g}: {w:.2f} m against {tt.TABLE_5_4_PER_OD[worst_od]:g} m; the per-EI "
        "agreement hides it because Table 5.4 takes the nearer of each EI's two ODs.")
    return "\n\n".join(parts)


def _thesis_net_on_thesis_curves() -> float:
    """The deployed net on Table 5.1/5.2's own curves, 0.5 to 4.5 m: the real-data ceiling."""
    w = MLPWeights.load(THESIS_WEIGHTS)
    R = np.linspace(0.5, 4.5, 81)
    hits = 0
    for od in ODS:
        I = tt.table_5_1_intensity(od, R)
        PN = np.nan_to_num(tt.table_5_2_pn(od, R), nan=20.0)
        hits += int((w.predict(np.column_stack((R, I, R * R * I, PN))) == tt.EI_OF_OD[od]).sum())
    return hits / (len(R) * len(ODS))


def classifier() -> tuple[str, float]:
    import json

    held = collect_dataset(seeds=(7,))
    acc, cm, per_od = vote_accuracy(MLPWeights.load().predict, held)
    size_rows = [[t] + [int(((held.target == t) & (held.od == od)).sum()) for od in ODS]
                 for t in TRAINING_TARGETS]
    about = json.loads(DEFAULT_WEIGHTS.read_text())["about"]
    thesis = {od: check_od(od).thesis_ei_accuracy for od in ODS}
    ceiling = _thesis_net_on_thesis_curves()
    overall = float(np.mean(list(thesis.values())))
    worst = sorted(thesis, key=thesis.get)[:2]
    return ("\n\n".join([
        "## 3. EI classifier",
        f"Our network, as its weights file records it: \"{about}\" (collect seeds 1 and 2). "
        f"The held-out set, {len(held.y)} valid scans of collect seed 7:",
        table(["target"] + [f"OD {od:g}" for od in ODS], size_rows),
        f"Held-out (seed 7) accuracy after the 3-scan vote: **{acc:.2%}**. Confusion matrix "
        "(rows: true EI1..4, columns: predicted):",
        table(["true \\ predicted", "EI1", "EI2", "EI3", "EI4"],
              [[f"EI{i + 1}"] + list(cm[i]) for i in range(4)]),
        table(["OD"] + [f"{od:g}" for od in ODS],
              [["ours, per OD"] + [f"{per_od[od]:.1%}" for od in ODS],
               ["thesis's deployed net on simulated door scans"]
               + [f"{thesis[od]:.1%}" for od in ODS]]),
        f"The deployed net (trained on {tt.THESIS_EI_TRAINING_SCANS:,} real scans) labels "
        f"{overall:.1%} of simulated "
        f"door scans correctly (mean over the ODs) and {ceiling:.1%} of points on the "
        f"thesis's own Table 5.1/5.2 curves; its worst ODs here are "
        f"{worst[0]:g} ({thesis[worst[0]]:.1%}) and {worst[1]:g} ({thesis[worst[1]]:.1%})."]),
            thesis)


def _od_steps(spec) -> tuple[tuple[float, float], ...]:
    """(time, OD) of the run's start and of each OD event, from its scenario file."""
    import yaml

    doc = yaml.safe_load(spec.scenario.read_text())
    steps = [(0.0, float(doc["parameters"]["sensor.od"]))]
    steps += [(float(e["t"]), float(e["set"]["sensor.od"])) for e in doc.get("events", [])
              if "sensor.od" in e.get("set", {})]
    return tuple(steps)


def envchange(specs, root: Path, out: Path) -> tuple[str, list[Check]]:
    rows, times = [], {}
    runs_all = [s for s in specs if s.experiment == "envchange"]
    if not runs_all:
        return "", []
    steps = _od_steps(runs_all[0])
    for method in METHODS:
        runs = [s for s in runs_all if s.method == method]
        per_step = np.array([an.reconvergence(s, root, steps) for s in runs])
        times[method] = per_step
        rows.append([method] + [an.median_range(list(per_step[:, i])) for i in range(3)])
    first = min(x.seed for x in specs if x.experiment == "envchange")
    panels = [(m, an.columns(s, root, ["time", "sensor.R", "sensor.valid", "esc.R_ref",
                                       "ei.EI"]))
              for m in METHODS for s in specs if s.experiment == "envchange" and s.method == m
              and s.seed == first]
    figures.runs(panels, out / "fig_envchange.png")
    worst = np.median(times["improved"], axis=0)[1:]
    ok = bool(np.all(worst <= 20))
    checks = [Check.of("improved re-converges within 20 s after each OD step",
                       " / ".join(f"{an.fmt(v)} s" for v in worst), ok,
                       "" if ok else "the slowest step is the one over 20 s")]
    title = " -> ".join(f"{od:g}" + (f" (t = {t:g} s)" if t else "") for t, od in steps)
    return "\n\n".join([
        f"## 6. Environment change: OD {title}",
        "Seconds after each change until R stays within 0.1 m of the new true optimum, "
        "median (min to max) over seeds:",
        table(["method", f"start (OD {steps[0][1]:g})"]
              + [f"after OD {od:g}" for _, od in steps[1:]], rows),
        "![environment change](fig_envchange.png)"]), checks


def improved_checks(c: experiment1.Cells, ods, targets) -> list[Check]:
    out = []
    for target in targets:
        for od in ods:
            cell = improved_goal.cell(
                lambda name, od=od, t=target: c.values(name, "improved", od, t),
                lambda name, od=od, t=target: c.values(name, "model-guided", od, t))
            out += improved_goal.checks(cell, f"{target} OD {od:g}")
    return out


def discussion(net: dict[float, float], checks: list[Check]) -> str:
    """What the report measured, in three lines: the classifier, the goal, the acceptance."""
    low = {od: a for od, a in net.items() if a < 0.8}
    bullets = [
        "- **The robot's network on simulated door scans:** "
        + ", ".join(f"OD {od:g} {a:.0%}" for od, a in net.items()) + "; below 80 % at OD "
        + (", ".join(f"{od:g}" for od in low) or "none") + " (section 3). A mean over the "
        "ODs would hide those."]
    goal = [c for c in checks if c.name.startswith(GOAL_NAMES)]
    if goal:
        bullets.append("- **The goal** (the robot's presets, the identified plant, the thesis's "
                       "classifier): " + "; ".join(f"{c.name}: {c.measured}, {c.verdict}"
                                                    for c in goal) + " (section 4.7).")
    failed = [ch for ch in checks if ch.verdict == "FAIL"]
    reasoned = sum(bool(ch.reason) for ch in failed)
    bullets.append(f"- **Acceptance:** {sum(ch.verdict == 'PASS' for ch in checks)} checks pass, "
                   f"{len(failed)} fail ({reasoned} of them with a measured reason) and "
                   f"{sum(ch.verdict == 'no evidence' for ch in checks)} are no evidence either "
                   "way.")
    return "## 8. Discussion\n\n" + "\n".join(bullets)


def reproduce(out: Path, seeds=tuple(range(1, 11)), ods=ODS, targets=TARGETS,
              workers: int | None = None, log=print, mismatch_cases=None,
              starts: int | None = None, sensitivity_cases=None,
              overwrite: bool = False, corridor_draws: int | None = None) -> tuple[Path, bool]:
    """Run everything into ``out`` and write ``out/report.md``; returns (path, all passed).
    ``mismatch_cases``, ``starts``, ``sensitivity_cases`` and ``corridor_draws`` reduce the
    matrix (``run_matrix``; None: all).

    ``out`` is new, empty or an earlier reproduction's (``folder.claim``): made by the same
    code, its complete runs are kept; ``overwrite`` starts afresh, removing its files only."""
    from cosim import outdir
    from cosim.tempdirs import TempDir
    from fmus.build import build_fmus
    from lidar_esc.reproduce import folder as rfolder

    out = Path(out)
    check_selection(ods, targets)
    outdir.check_path(out)
    outdir.refuse_if_held_above(out)
    start = time.perf_counter()
    build_fmus(Path(__file__).resolve().parents[2] / "build" / "fmus")
    jobs, specs = run_matrix(list(seeds), ods=ods, targets=targets,
                             mismatch_cases=mismatch_cases, starts=starts,
                             sensitivity_cases=sensitivity_cases,
                             corridor_draws=corridor_draws)
    made_by = rfolder.fingerprint()
    with outdir.OutDir(out).lock() as claimed:
        folder = claimed.folder
        earlier = rfolder.claim(folder, overwrite, made_by)
        experiments = [str(j.out) for j in jobs] + rfolder.listed_names(earlier, "experiments")
        files = rfolder.listed_names(earlier, "files")
        rfolder.mark(folder, made_by, experiments, files, complete=False)
        staging = TempDir("report")
        try:
            figs = staging.path / "report"  # beside the folder's own .owner file
            figs.mkdir()
            path, ok = _report(out, figs, jobs, specs, seeds, ods, targets, workers, log, start)
            files += rfolder.publish(folder, figs, files)
        finally:
            staging.cleanup()
        rfolder.mark(folder, made_by, experiments, files, complete=True)
    log(f"report: {path} ({time.perf_counter() - start:.0f} s wall time)")
    return path, ok


def _report(out: Path, figs: Path, jobs, specs, seeds, ods, targets, workers, log,
            start: float) -> tuple[Path, bool]:
    """Run the matrix into ``out`` and write the report and its figures into ``figs``."""
    timings = {}

    def timed(name, fn):
        t = time.perf_counter()
        result = fn()
        timings[name] = time.perf_counter() - t
        log(f"{name}: {timings[name]:.1f} s")
        return result

    statuses = timed(f"{len(specs)} co-simulation runs",
                     lambda: execute(jobs, specs, out, workers=workers))
    failed = [s for s, st in statuses.items() if st != "completed"]
    for s in failed[:5]:
        log(f"run failed: {s.directory(out)}: {failure(s, out)}")
    if failed:
        first = failed[0]
        raise RunsFailedError(f"{len(failed)} of {len(specs)} runs did not complete (first: "
                              f"{first.directory(out)}: {failure(first, out)}); no report was "
                              "written")
    fitting, checks = timed("data fitting", lambda: data_fitting(figs))
    sections = [fitting, timed("off-line optimum", offline)]
    text, net = timed("EI classifier", classifier)
    sections.append(text)
    text, exp1, cells = timed("experiment I report", lambda: experiment1.section(
        specs, out, figs, list(seeds), ods, targets))
    sections.append(text)
    text, exp2 = timed("experiment II report", lambda: experiment2.section(specs, out, figs,
                                                                            ods))
    sections.append(text)
    text, env = timed("environment change", lambda: envchange(specs, out, figs))
    sections.append(text)
    text, mis = timed("model mismatch", lambda: mismatch.section(specs, out))
    sections.append(text)
    checks += exp1 + improved_checks(cells, ods, targets) + exp2 + env + mis
    ok = all(ch.verdict != "FAIL" for ch in checks)
    wall = time.perf_counter() - start
    timing_rows = [[k, f"{v:.1f}"] for k, v in timings.items()]
    head = ["# Thesis chapter 5, reproduced in co-simulation",
            f"Generated by `lidar-esc reproduce` in {wall:.0f} s of wall time.",
            "## Acceptance checks", checks_table(checks)]
    tail = [discussion(net, checks), "## Wall time",
            table(["part", "seconds"], timing_rows)]
    (figs / "report.md").write_text("\n\n".join(head + [s for s in sections if s] + tail)
                                    + "\n")
    return out / "report.md", ok
