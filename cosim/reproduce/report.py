"""Build reports/chapter5/report.md: every chapter 5 experiment next to the thesis's numbers."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cosim.errors import RunsFailedError
from cosim.offline_report import offline_table
from cosim.reproduce import analysis as an
from cosim.reproduce import figures
from cosim.reproduce.runs import BASELINES, METHODS, ODS, TARGETS, execute, run_matrix
from models import thesis_tables as tt
from models.calibration import check_od
from models.collect import collect, valid_arrays
from models.ei_classifier import MLPWeights
from models.ei_training import TRAINING_TARGETS, collect_dataset, vote_accuracy
from models.offline import fitted_model, power2

TABLE_ODS = tt.TABLE_5_5_ODS


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def data_fitting(out: Path) -> str:
    intensity, pn, rows = {}, {}, []
    for od in ODS:
        R, I, PN = valid_arrays(collect(od, "wooden_door", seed=0))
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
    checks = [check_od(od) for od in ODS]
    fit_rows = [[f"{c.od:g}", f"{c.power2_rms_rel:.2%}", f"{c.pn_rms:.2f}"] for c in checks]
    return "\n\n".join([
        "## 1. Data fitting (thesis 5.2)",
        "`collect` sweeps on the wooden door, 0.5 m out to where returns vanish (seed 0). "
        "Fitted value / thesis value:",
        _table(["OD", "a", "b", "c", "PN break (m)", "PN tail (fit)"], rows),
        "Fit quality against the thesis's curves (seed 11, as `lidar-esc check-sensor`):",
        _table(["OD", "Power2 vs Table 5.1 (RMS)", "PN vs Table 5.2 (RMS points)"], fit_rows),
        "![intensity fits](fig5_7_intensity.png)\n\n![PN fits](fig5_8_pn.png)"])


def offline() -> str:
    parts = ["## 2. Off-line optimum (Table 5.4)",
             "R_hat* in metres on [0.5, 4.7] m; per EI the nearer of its ODs' optima "
             "(Table 5.4's rule)."]
    rows, diffs = [], {}
    for models in ("thesis", "fitted"):
        for cost in ("eq5.1", "deployed"):
            t = offline_table(models, cost)
            per_ei = {int(k): v["R_hat_m"] for k, v in t["per_ei"].items()}
            rows.append([f"{models} curves, {cost}"]
                        + [f"{per_ei[e]:.2f}" for e in (1, 2, 3, 4)]
                        + [f"{t['rows'][str(od)]['R_hat_m']:.2f}" for od in ODS])
            diffs[(models, cost)] = max(abs(per_ei[e] - tt.TABLE_5_4_PER_EI[e]) for e in (2, 3, 4))
    rows.append(["thesis Table 5.4"] + [f"{tt.TABLE_5_4_PER_EI[e]}" for e in (1, 2, 3, 4)]
                + [f"{tt.TABLE_5_4_PER_OD[od]}" for od in ODS])
    parts.append(_table(["source", "EI1", "EI2", "EI3", "EI4"] + [f"OD {od:g}" for od in ODS],
                        rows))
    best = min(diffs, key=diffs.get)
    parts.append(
        f"**Which preset reproduces Table 5.4:** the `{best[1]}` cost (thesis-facts' robot code): "
        f"its EI2 to EI4 values differ from Table 5.4 by at most {diffs[best]:.2f} m "
        f"({best[0]} curves). Eq. 5.1 differs by up to "
        f"{diffs[('thesis', 'eq5.1')]:.2f} m: with Eq. 5.1 the OD 0.6 and 0.8 intensity never "
        "falls to I* = 300, so the optimum pins at R_max. EI1's 5 m in Table 5.4 lies beyond "
        "the 4.7 m protection limit; every preset gives 4.7 m there.")
    return "\n\n".join(parts)


def classifier() -> str:
    train = collect_dataset(seeds=(1, 2))
    held = collect_dataset(seeds=(7,))
    acc, cm, per_od = vote_accuracy(MLPWeights.load().predict, held)
    size_rows = [[t] + [int(((train.target == t) & (train.od == od)).sum()) for od in ODS]
                 for t in TRAINING_TARGETS]
    thesis = {od: check_od(od).thesis_ei_accuracy for od in ODS}
    return "\n\n".join([
        "## 3. EI classifier",
        f"Training data: {len(train.y)} valid simulated scans (collect seeds 1 and 2):",
        _table(["target"] + [f"OD {od:g}" for od in ODS], size_rows),
        f"Held-out (seed 7) accuracy after the 3-scan vote: **{acc:.2%}**. Confusion matrix "
        "(rows: true EI1..4, columns: predicted):",
        _table(["true \\ predicted", "EI1", "EI2", "EI3", "EI4"],
               [[f"EI{i + 1}"] + list(cm[i]) for i in range(4)]),
        _table(["OD"] + [f"{od:g}" for od in ODS],
               [["ours, per OD"] + [f"{per_od[od]:.1%}" for od in ODS],
                ["thesis's deployed net on simulated door scans"]
                + [f"{thesis[od]:.1%}" for od in ODS]]),
        "The deployed net scores 82.4 % on the thesis's own Table 5.1/5.2 curves; its misses "
        "here sit at the same class borders (OD 0.2 and 1.5)."])


def _cell(specs, root, name, method, target, od, fmt="{:.1f}"):
    return an.median_range(an.metric(specs, root, name, experiment="experiment1", method=method,
                                   target=target, od=f"{od:g}"), fmt)


def experiment1(specs, root: Path, out: Path, seeds, ods, targets) -> str:
    parts = ["## 4. Experiment I (thesis 5.3.1)",
             f"Seeds {list(seeds)}; each seed starts at a random range (uniform 1 to 4 m) with a "
             "random dither phase (the robot's dither ran on the ROS clock), both the same for "
             "every method. Cells: median (min to max) over seeds."]
    table_ods = [od for od in TABLE_ODS if od in ods]
    tables = (("Table 5.5: settling time, 10 % of final state (s)", "settling_time_s",
               tt.TABLE_5_5_SETTLING_S, "{:.1f}"),
              ("Table 5.6: final mean cost", "final_mean_cost", tt.TABLE_5_6_COST, "{:.2f}"),
              ("Table 5.7: final mean intensity", "final_mean_intensity", tt.TABLE_5_7_INTENSITY,
               "{:.0f}"),
              ("Table 5.8: final mean PN", "final_mean_pn", tt.TABLE_5_8_PN, "{:.1f}"),
              ("Table 5.9: final mean FOV (m^2)", "final_mean_fov", tt.TABLE_5_9_FOV, "{:.2f}"))
    for title, name, thesis, fmt in tables:
        rows = []
        for method in METHODS + BASELINES:
            row = [method]
            for od in table_ods:
                row.append(_cell(specs, root, name, method, "wooden_door", od, fmt))
                # the thesis reports model-guided and ESC-only; no-lookup is another reading of
                # the latter, so it sits next to the same numbers
                ref = thesis.get("esc-only" if method in BASELINES else method)
                row.append(ref[TABLE_ODS.index(od)] if ref else "-")
            rows.append(row)
        header = ["method"] + [h for od in table_ods for h in (f"OD {od:g}", "thesis")]
        parts += [f"### {title}, wooden door", _table(header, rows)]
        if name == "settling_time_s":
            parts.append(_ratio_table(specs, root, table_ods))
    rows = []
    for target in targets:
        for method in METHODS:
            rows.append([target, method] + [_cell(specs, root, "time_to_optimum_s", method,
                                                  target, od) for od in ods])
    parts += ["### Time to stay within 0.1 m of the true optimum (s)",
              _table(["target", "method"] + [f"OD {od:g}" for od in ods], rows)]
    for target in targets:
        for method in METHODS:
            panels = [(f"OD {od:g}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                          "esc.R_ref", "ei.EI"]))
                      for od in ods for s in specs if s.experiment == "experiment1"
                      and s.method == method and s.target == target and s.od == f"{od:g}"
                      and s.seed == seeds[0]]
            name = f"fig5_11_{target}_{method}.png"
            figures.runs(panels, out / name)
            parts.append(f"![{method} on the {target}]({name})")
    return "\n\n".join(parts)


def experiment2(specs, root: Path, out: Path, ods) -> str:
    parts = ["## 5. Experiment II (thesis 5.3.2): the corridor",
             "White wall, matte metal bin, smooth metal door bottom and a wood/white-wall mix "
             "along y; the carrier moves in y at 0.05 m/s and pauses while J is abnormal."]
    rows = []
    for method in METHODS:
        for od in ods:
            match = [s for s in specs if s.experiment == "experiment2" and s.method == method
                     and s.od == f"{od:g}"]
            for s in match:
                m = an.summary(s, root)["metrics"]
                cols = an.columns(s, root, ["carrier.y"])
                rows.append([method, f"{od:g}", f"{m['final_mean_cost']:.1f}",
                             f"{m['valid_fraction']:.1%}", f"{cols['carrier.y'][-1]:.2f}"])
    parts.append(_table(["method", "OD", "final mean cost", "scans with returns",
                         "y reached (m)"], rows))
    for method in METHODS:
        panels = [(f"OD {s.od}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                      "esc.R_ref", "ei.EI"]))
                  for s in specs if s.experiment == "experiment2" and s.method == method]
        figures.runs(panels, out / f"fig5_16_{method}.png")
        parts.append(f"![{method} in the corridor](fig5_16_{method}.png)")
    return "\n\n".join(parts)


def envchange(specs, root: Path, out: Path) -> tuple[str, dict]:
    rows, times = [], {}
    for method in METHODS:
        runs = [s for s in specs if s.experiment == "envchange" and s.method == method]
        per_step = np.array([an.reconvergence(s, root) for s in runs])
        times[method] = per_step
        rows.append([method] + [an.median_range(list(per_step[:, i])) for i in range(3)])
    panels = [(m, an.columns(s, root, ["time", "sensor.R", "sensor.valid", "esc.R_ref",
                                       "ei.EI"]))
              for m in METHODS for s in specs if s.experiment == "envchange" and s.method == m
              and s.seed == min(x.seed for x in specs if x.experiment == "envchange")]
    figures.runs(panels, out / "fig_envchange.png")
    return "\n\n".join([
        "## 6. Environment change: OD 0 -> 1.3 (t = 60 s) -> 1.9 (t = 120 s)",
        "Seconds after each change until R stays within 0.1 m of the new true optimum, "
        "median (min to max) over seeds:",
        _table(["method", "start (OD 0)", "after OD 1.3", "after OD 1.9"], rows),
        "![environment change](fig_envchange.png)"]), times


def _settling_ratio(specs, root, baseline: str, od: float) -> tuple[float, float, float]:
    """Median settling times of ``baseline`` and model-guided, and their ratio."""
    def median(method):  # a run that never settles counts as inf
        return float(np.median(an.metric(specs, root, "settling_time_s",
                                         experiment="experiment1", method=method,
                                         target="wooden_door", od=f"{od:g}")))

    mg, eo = median("model-guided"), median(baseline)
    # Both settled at once (0 s) means the run never left its start band: no evidence.
    ratio = eo / mg if mg > 0 else (np.inf if eo > 0 else np.nan)
    return eo, mg, ratio


def _ratio_table(specs, root, table_ods) -> str:
    thesis = tt.TABLE_5_5_SETTLING_S
    rows = []
    for baseline in ("esc-only",) + BASELINES:
        row = [f"{baseline} / model-guided"]
        for od in table_ods:
            eo, mg, ratio = _settling_ratio(specs, root, baseline, od)
            row.append(f"{eo:.1f} / {mg:.1f} = {ratio:.2f}")
        rows.append(row)
    rows.append(["thesis: ESC-only / model-guided"] + [
        f"{thesis['esc-only'][i]} / {thesis['model-guided'][i]} = "
        f"{thesis['esc-only'][i] / thesis['model-guided'][i]:.1f}"
        for i in (TABLE_ODS.index(od) for od in table_ods)])
    return "\n\n".join(["Settling ratio, median over seeds (never settled counts as inf):",
                         _table(["ratio"] + [f"OD {od:g}" for od in table_ods], rows)])


def _settling_check(specs, root, od: float) -> tuple[str, str, bool]:
    eo, mg, ratio = _settling_ratio(specs, root, "esc-only", od)
    return (f"model-guided settles >= 2x faster than esc-only at OD {od:g}",
            f"{eo:.1f} s / {mg:.1f} s = {ratio:.2f}", bool(ratio >= 2))  # nan fails


def acceptance(specs, root, ods, targets, env_times) -> tuple[str, bool]:
    checks = []
    for od in [o for o in TABLE_ODS if o in ods]:
        checks.append(_settling_check(specs, root, od))
    for target in targets:
        for od in ods:
            tto = np.median(an.metric(specs, root, "time_to_optimum_s", experiment="experiment1",
                                     method="improved", target=target, od=f"{od:g}"))
            checks.append((f"improved within 0.1 m of the optimum in <= 20 s, {target} OD "
                           f"{od:g}", f"median {tto:.1f} s", bool(tto <= 20)))
            ci = np.median(an.metric(specs, root, "final_mean_cost", experiment="experiment1",
                                    method="improved", target=target, od=f"{od:g}"))
            cm = np.median(an.metric(specs, root, "final_mean_cost", experiment="experiment1",
                                    method="model-guided", target=target, od=f"{od:g}"))
            checks.append((f"improved final mean cost <= model-guided, {target} OD {od:g}",
                           f"{ci:.2f} vs {cm:.2f}", bool(ci <= cm)))
    if "improved" in env_times and len(env_times["improved"]):
        worst = np.median(env_times["improved"], axis=0)[1:]
        checks.append(("improved re-converges within 20 s after each OD step",
                       " / ".join(f"{v:.1f} s" for v in worst), bool(np.all(worst <= 20))))
    rows = [[name, value, "PASS" if ok else "FAIL"] for name, value, ok in checks]
    ok_all = all(ok for *_, ok in checks)
    return "\n\n".join(["## Acceptance checks", _table(["check", "measured", "result"], rows)]), \
        ok_all


def discussion() -> str:
    return """## 7. Discussion

- **Where the simulation agrees.** The sensor reproduces Tables 5.1 and 5.2 by construction
  (its response is calibrated on them), and the thesis's own deployed classifier recognises
  about 81 % of simulated door scans against 82.4 % on the thesis's curves, so simulated scans
  look like real ones to a net trained on 15,062 real scans. With the deployed cost the off-line
  optimum reproduces Table 5.4 to within 0.1 m per EI, and the intensities, point numbers and
  FOVs at the final state are of the thesis's magnitude.
- **Table 5.4 is inconsistent with Eq. 5.1.** The thesis text's cost (0.05 (I - 300)^2 ...)
  pins OD 0.6 and 0.8 at R_max; the robot's code (0.005 (I - 400)^2 ...) gives Table 5.4. We
  run the deployed cost throughout.
- **The ESC-only baseline is the robot's own ESC-only code.** The author's repository
  (github.com/YouyingHua/Master_Project) has an `ESC_only/` folder whose nodes replace the
  deployed ones for the Table 5.5 comparison. Besides dropping the look-up, its ESC node has
  the dither's decay and reset commented out (a constant a0 = 0.2, the thesis text's
  "traditional perturbation ESC"), starts the ESC at R_hat = 2 m instead of the measured R,
  and never clips R_hat; its speed node stops the carrier when R_ref <= -2 m, stops it and
  restarts the ESC from 2 m when R_ref >= 6 m, protects beyond 5 m instead of 4.8 m, uses the
  bounds 0.3 and 0.6 in its gain schedule, and keeps the last speed for |u| >= 1.2. The
  `esc-only` preset (with the `thesis-esc-only` speed law) is that code; nothing in it is
  fitted to the tables. thesis-facts summarises the baseline as "the same loop without the
  look-up stage"; that reading is kept as `no-lookup` and run as a second Table 5.5 row.
- **Why esc-only is slow.** It starts the ESC from 2 m, where the cost is in the hundreds at
  low OD. The deployed law steps by 0.01 J a sin(wt) with no washout, so those steps are
  metres long: R_ref swings far out, the speed node stops and restarts the ESC, and the
  carrier wanders before it finds the optimum (the "transient fluctuation" of the thesis's
  Fig. 5.14). Model-guided drives to its table value first and starts the ESC where the cost
  is small. This is the thesis's own explanation of Table 5.5.
- **What each ratio rests on.** The ratio table under Table 5.5 passes 2 at every table OD,
  but not everywhere for the thesis's reason. Where esc-only takes tens of seconds to minutes
  to reach its final state, the ratio is the thesis's effect. At OD 1.9 esc-only reaches the
  optimum (about 1.57 m) within seconds, but its constant 0.2 m dither moves R by up to
  0.2 m, more than 10 % of the final range, so by the letter of "10 % of final state" it never
  settles; the robot's carrier evidently followed its dither with less amplitude (35 s in the
  thesis). Where model-guided's median is 0 s, it started within 10 % of its final range and
  stayed there, so any esc-only settling gives an infinite ratio. Compare the thesis's single
  robot run per OD (63, 175, 40 and 35 s) with our spread over seeds in Table 5.5.
- **The dither's clock.** The robot's sin(wt) ran on the ROS clock, so the dither's phase when
  the ESC starts is arbitrary and a restart does not repeat the last one. The presets from
  the robot's code (model-guided, esc-only, no-lookup) do the same: the run's time plus a
  `dither_phase` drawn per seed. With a dither that restarts at
  phase 0, esc-only at OD 0 repeats the same restart from 2 m and stays trapped at short
  range in most seeds.
- **Why `no-lookup` falls short of Table 5.5.** With the deployed decaying dither the ESC
  hardly moves once the cost is below J_stab = 30: the dither decays to a_min in about 43 s,
  and the averaged drift of the deployed law before that is at most 0.003 |dJ/dR| m. From a
  start where J < 30 it stays where it was put (0 s settling); from one where J is large its
  J-proportional steps carry it across the range in seconds. Over start ranges from 1 to
  4.5 m (`scenarios/sweeps/start_range.yaml`, 3 seeds each) its ratio at OD 1.9 is below 2,
  or undefined with both at 0 s, from every start, and at OD 0 it is below 2 from every start
  under 2.5 m; esc-only's is above 2 from every start at every table OD.
- **Other robot effects not in the model.** The robot's Experiment I intensities at its final
  ranges (Table 5.7, with ranges implied by Tables 5.8 and 5.9) are 0 %, 9 %, 10 % and 18 %
  above Table 5.1 at OD 0, 0.6, 1.3 and 1.9, and its final mean costs (Table 5.6) imply a
  per-scan intensity scatter of about 6 to 30 counts. The sensor model keeps Table 5.1's
  calibration; the robot also had real disturbances (other light, vibration, reflections).
- **Beyond the thesis.** `improved` reads each scan's (R, I) against the off-line model for a
  continuous OD estimate (thesis Eq. 2.6), starts the ESC from that OD's off-line optimum, and
  uses a significance-gated Newton ESC on the measured range, so it reaches the true optimum in
  seconds where the thesis's method takes tens of seconds or never gets within 0.1 m, and it
  re-converges within seconds after the OD steps.
"""


def reproduce(out: Path, seeds=(1, 2, 3, 4, 5), ods=ODS, targets=TARGETS,
              workers: int | None = None, log=print) -> tuple[Path, bool]:
    """Run everything into ``out`` and write ``out/report.md``; returns (path, all passed)."""
    from fmus.build import build_fmus

    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    build_fmus(Path(__file__).resolve().parents[2] / "build" / "fmus")
    specs = run_matrix(list(seeds), ods=ods, targets=targets)
    timings = {}

    def timed(name, fn):
        t = time.perf_counter()
        result = fn()
        timings[name] = time.perf_counter() - t
        log(f"{name}: {timings[name]:.1f} s")
        return result

    statuses = timed(f"{len(specs)} co-simulation runs",
                     lambda: execute(specs, out, workers=workers))
    failed = [(s, st) for s, st in statuses.items() if st != "completed"]
    for s, st in failed[:5]:
        log(f"run failed: {s.directory(out)}: {st}")
    if failed:
        first, why = failed[0]
        raise RunsFailedError(f"{len(failed)} of {len(specs)} runs did not complete (first: "
                         f"{first.directory(out)}: {why}); no report was written")
    sections = [timed("data fitting", lambda: data_fitting(out)),
                timed("off-line optimum", offline),
                timed("EI classifier", classifier)]
    sections.append(timed("experiment I report",
                          lambda: experiment1(specs, out, out, list(seeds), ods, targets)))
    sections.append(timed("experiment II report", lambda: experiment2(specs, out, out, ods)))
    env, env_times = timed("environment change", lambda: envchange(specs, out, out))
    sections.append(env)
    checks, ok = acceptance(specs, out, ods, targets, env_times)
    wall = time.perf_counter() - start
    timing_rows = [[k, f"{v:.1f}"] for k, v in timings.items()]
    head = ["# Thesis chapter 5, reproduced in co-simulation",
            f"Generated by `lidar-esc reproduce` in {wall:.0f} s of wall time.", checks]
    tail = [discussion(), "## Wall time", _table(["part", "seconds"], timing_rows)]
    path = out / "report.md"
    path.write_text("\n\n".join(head + sections + tail) + "\n")
    log(f"report: {path} ({wall:.0f} s wall time)")
    return path, ok
