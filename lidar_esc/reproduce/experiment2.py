"""Experiment II of the reproduction (thesis 5.3.2): the corridor, each statement of the thesis a
prediction with a verdict, and how each verdict moves with each value that was chosen."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import corridor_forecast, figures
from lidar_esc.reproduce.checks import NO_EVIDENCE, Check, table
from lidar_esc.reproduce.runs import METHODS, RunSpec
from models.corridor import last_move, segment_views
from models.model_guided import LateralHoldParams, esc_preset

COLUMNS = ["time", "carrier.x", "carrier.y", "esc.J", "ei.EI", "sensor.valid"]
LITTLE = 0.10  # "little response": J above J_abn for less than this share of the time in view
BIN_SEEN_S = (40.0, 50.0)  # thesis: "the LiDAR detected the garbage bin in 40s to 50s"
BIN_HIT_ODS = (0.0, 0.2, 1.9)  # thesis: "in OD=0, 0.2 and 0.9 ... especially in OD=1.9"
QUIET_ODS = (0.0, 0.6, 1.3)  # thesis: "OD=0, 0.6 and 1.3 had little responses" (smooth metal)
SMALL_ODS = (0.0, 1.3)  # thesis: "unless the cost value was already small like OD=0, 1.3"
EI_WINDOW_S = 5.0  # EI before and after the central beam moves onto the next surface
COST_WINDOW_S = 10.0  # the first and the last seconds of a run, for "reduces J"
TUNED = ("the bin's position (first seen near 45 s) was chosen from this statement",
         "the smooth metal's diffuse haze (26 % of SICK's white, models/materials.py) was "
         "chosen from this statement")


def _layout(spec: RunSpec) -> str:
    p = dict(spec.params)
    if "sensor.layout" in p:
        return str(p["sensor.layout"])
    return yaml.safe_load(spec.scenario.read_text())["parameters"]["sensor.layout"]


@dataclass(frozen=True)
class Corridor:
    """One corridor run's measures for the statements of 5.3.2."""

    od: float
    bin_seen: float | None
    bin_abnormal: float | None
    metal_abnormal: float | None
    mix_reached: float | None
    stop: float
    ei_followed: list[bool]  # per target change the central beam met: did EI change?
    J_first: float
    J_last: float


def measure(spec: RunSpec, root: Path) -> Corridor:
    c = an.columns(spec, root, COLUMNS)
    t, J, ei = c["time"], c["esc.J"], c["ei.EI"]
    views = segment_views(t, c["carrier.x"], c["carrier.y"], J, _layout(spec),
                          LateralHoldParams().J_stop)

    def first(name):
        return next(v for v in views if v.material.partition("*")[0] == name)

    followed = []
    for prev, nxt in zip(views, views[1:], strict=False):
        t0 = nxt.centre_reached_s
        if t0 is None or prev.material.partition("*")[0] == nxt.material.partition("*")[0]:
            continue
        before = ei[(t > t0 - EI_WINDOW_S) & (t <= t0) & (ei > 0)]
        after = ei[(t > t0) & (t <= t0 + EI_WINDOW_S) & (ei > 0)]
        if len(before) and len(after):
            followed.append(bool(np.any(np.isin(after, before, invert=True))))
    ok = (c["sensor.valid"] > 0) & (J != 0.0)
    start = t[ok][0] if ok.any() else t[0]
    J_first = J[ok & (t <= start + COST_WINDOW_S)]
    J_last = J[ok & (t > t[-1] - COST_WINDOW_S)]
    return Corridor(float(spec.od), first("matte_metal").first_seen_s,
                    first("matte_metal").abnormal_fraction, first("smooth_metal").abnormal_fraction,
                    first("wood_wall_mix").centre_reached_s, float(t[-1]), followed,
                    float(np.mean(J_first)) if len(J_first) else np.nan,
                    float(np.mean(J_last)) if len(J_last) else np.nan)


def _med(values) -> float:
    vals = [np.nan if v is None else v for v in values]
    return an.median(vals) if vals else np.nan


@dataclass(frozen=True)
class Statement:
    quote: str
    prediction: str
    tuned: str = ""  # what was chosen from this very statement (its verdict is then no evidence)


STATEMENTS = (
    Statement("the LiDAR detected the garbage bin in 40s to 50s",
              f"the bin first comes into view {BIN_SEEN_S[0]:g} to {BIN_SEEN_S[1]:g} s in, at "
              "every OD (median over seeds)", TUNED[0]),
    Statement("in OD=0, 0.2 and 0.9 the first disturbance had a noticeable effect ... "
              "especially in OD=1.9",
              f"with the bin in view J exceeds J_abn for {LITTLE:.0%} or more of the time at OD "
              + ", ".join(f"{od:g}" for od in BIN_HIT_ODS) + " (0.9 is no OD of the thesis's "
              "filters)"),
    Statement("OD=0, 0.6 and 1.3 had little responses to this disturbance (the smooth metal)",
              f"with the smooth metal in view J exceeds J_abn for less than {LITTLE:.0%} of the "
              "time at OD " + ", ".join(f"{od:g}" for od in QUIET_ODS), TUNED[1]),
    Statement("When the detection target changed, EI changed accordingly in most cases",
              f"the published EI takes a new value within {EI_WINDOW_S:g} s after the central "
              "beam moves onto another material, in more than half of those moves"),
    Statement("the model-guided ESC succeeds in reducing the cost value J, unless the cost "
              "value was already small like OD=0, 1.3",
              f"J's mean over the last {COST_WINDOW_S:g} s is below its mean over the first "
              f"{COST_WINDOW_S:g} s at every OD but " + ", ".join(f"{od:g}" for od in SMALL_ODS)
              + ", where it starts below J_stab"),
)


def verdicts(runs: list[Corridor]) -> list[tuple[str, bool | None]]:
    """(measured, holds) for each statement, over runs of one method (any ODs)."""
    ods = sorted({r.od for r in runs})
    by = {od: [r for r in runs if r.od == od] for od in ods}
    seen = {od: _med(r.bin_seen for r in by[od]) for od in ods}
    ok1 = all(BIN_SEEN_S[0] <= v <= BIN_SEEN_S[1] for v in seen.values())
    hit = [od for od in ods if od in BIN_HIT_ODS]
    bin_share = {od: _med(r.bin_abnormal for r in by[od]) for od in ods}
    ok2 = all(bin_share[od] >= LITTLE for od in hit if bin_share[od] == bin_share[od]) \
        if hit else None
    quiet = [od for od in ods if od in QUIET_ODS]
    metal = {od: _med(r.metal_abnormal for r in by[od]) for od in ods}
    ok3 = all(metal[od] < LITTLE for od in quiet if metal[od] == metal[od]) if quiet else None
    moves = [f for r in runs for f in r.ei_followed]
    ok4 = (sum(moves) > len(moves) / 2) if moves else None
    j_stab = esc_preset("thesis-deployed").esc.J_stab
    first = {od: _med(r.J_first for r in by[od]) for od in ods}
    last = {od: _med(r.J_last for r in by[od]) for od in ods}
    known = [od for od in ods if first[od] == first[od] and last[od] == last[od]]
    ok5 = all((first[od] < j_stab) if od in SMALL_ODS else (last[od] < first[od])
              for od in known) if known else None
    return [
        (", ".join(f"OD {od:g} {an.fmt(v)} s" for od, v in seen.items()), ok1),
        (", ".join(f"OD {od:g} {_pct(bin_share[od])}" for od in hit) or "no such OD ran", ok2),
        (", ".join(f"OD {od:g} {_pct(metal[od])}" for od in quiet) or "no such OD ran", ok3),
        (f"{sum(moves)} of {len(moves)} moves", ok4),
        (", ".join(f"OD {od:g} {an.fmt(first[od])} -> {an.fmt(last[od])}" for od in ods)
         + ("" if len(known) == len(ods) else " (no valid cost at the end: left out)"), ok5)]


def _pct(value: float | None) -> str:
    return "-" if value is None or value != value else f"{value:.0%}"


def _word(ok: bool | None) -> str:
    return "no evidence" if ok is None else "holds" if ok else "does not hold"


def section(specs, root: Path, out: Path, ods) -> tuple[str, list[Check]]:
    if not any(s.experiment == "experiment2" for s in specs):
        return ("## 5. Experiment II (thesis 5.3.2): the corridor\n\nNo corridor runs for "
                "these seeds and ODs (its sweep file lists its own seeds)."), []
    hold = LateralHoldParams()
    parts = ["## 5. Experiment II (thesis 5.3.2): the corridor",
             "White wall, the matte metal bin, the smooth metal door bottom and a wood/white-wall "
             f"mix along y (`models/materials.py` gives each remission's source). As on the "
             f"robot the carrier moves along y once {hold.n} cost messages in a row are below "
             f"{hold.J_go:g} in ESC mode, and stops after {hold.n} above {hold.J_stop:g}. A "
             "segment is in view while any beam can hit it. Medians over the corridor seeds."]
    measured = {m: [measure(s, root) for s in specs if s.experiment == "experiment2"
                    and s.method == m] for m in METHODS}
    rows = [[m, f"{od:g}", an.fmt(_med(r.bin_seen for r in rs)),
             _pct(_med(r.bin_abnormal for r in rs)), _pct(_med(r.metal_abnormal for r in rs)),
             an.fmt(_med(r.mix_reached for r in rs)),
             f"{sum(f for r in rs for f in r.ei_followed)} of "
             f"{sum(len(r.ei_followed) for r in rs)}"]
            for m, runs in measured.items() for od in sorted({r.od for r in runs})
            for rs in [[r for r in runs if r.od == od]]]
    parts.append(table(["method", "OD", "bin first seen (s)", "J > J_abn with bin in view",
                        "J > J_abn with smooth metal in view", "centre on wood/wall at (s)",
                        "EI changed at a target change"], rows))
    checks = []
    lines = ["**Section 5.3.2, statement by statement, as predictions for model-guided:**"]
    for st, (value, ok) in zip(STATEMENTS, verdicts(measured["model-guided"]), strict=True):
        verdict = NO_EVIDENCE if st.tuned or ok is None else ("PASS" if ok else "FAIL")
        checks.append(Check(f"5.3.2: \"{st.quote}\"", value, verdict,
                            st.tuned or ("" if ok else f"predicted: {st.prediction}")))
        lines.append(f"- *\"{st.quote}\"*. Prediction: {st.prediction}. Measured: {value}. "
                     f"Verdict: {_word(ok)}" + (f" ({st.tuned}, so no evidence either way)"
                                                if st.tuned else "") + ".")
    parts += ["\n".join(lines), stops(specs, root), corridor_forecast.section(specs, root),
              sensitivity(specs, root, measured["model-guided"])]
    for method in METHODS:
        panels = [(f"OD {s.od}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                      "esc.R_ref", "ei.EI"]))
                  for s in specs if s.experiment == "experiment2" and s.method == method
                  and s.seed == min(x.seed for x in specs if x.experiment == "experiment2")]
        figures.runs(panels, out / f"fig5_16_{method}.png")
        parts.append(f"![{method} in the corridor](fig5_16_{method}.png)")
    return "\n\n".join(p for p in parts if p), checks


STALL_COLUMNS = ["time", "carrier.y", "esc.mode", "ei.EI", "esc.R_ref", "sensor.valid"]


def stall(spec: RunSpec, root: Path) -> tuple[float, float, float, float] | None:
    """A corridor run that stops short of the wood/wall mix: (y where it stopped, when, the
    share of its later scans in look-up mode, the share of its later EI votes that differ
    from the one before); None if it reaches the mix."""
    c = an.columns(spec, root, STALL_COLUMNS)
    t, y = c["time"], c["carrier.y"]
    mix = next(v for v in segment_views(t, np.zeros_like(t), y, np.zeros_like(t),
                                        _layout(spec)) if v.material.startswith("wood_wall"))
    if mix.centre_reached_s is not None:
        return None
    k = last_move(y) or 0
    after = slice(k, None)
    changes = int(np.count_nonzero(np.diff(c["ei.EI"][after]) != 0))
    messages = max(1, int(np.count_nonzero(c["sensor.valid"][after])) // 3)  # 3 returns each
    return (float(y[k]), float(t[k]), float(np.mean(c["esc.mode"][after] == 0)),
            min(changes / messages, 1.0))


def stops(specs, root: Path) -> str:
    """Which model-guided corridor runs stop before the wood/wall mix, and what they do then."""
    runs = [s for s in specs if s.experiment == "experiment2" and s.method == "model-guided"]
    rows = []
    for s in runs:
        st = stall(s, root)
        if st is not None:
            rows.append([s.od, s.seed, f"{st[0]:.2f}", f"{st[1]:.0f}", f"{st[2]:.0%}",
                         f"{st[3]:.0%}"])
    if not rows:
        return (f"Every one of the {len(runs)} model-guided corridor runs reaches the wood/wall "
                "mix past the smooth metal.")
    return "\n\n".join([
        f"**Where the corridor stops.** {len(rows)} of {len(runs)} model-guided runs never "
        "bring the central beam onto the wood/wall mix past the smooth metal. For each, where "
        "and when its lateral motion stopped for good, the share of its later scans in "
        "look-up mode (the lateral motion moves only in ESC mode), and the share of its later "
        "cost messages whose EI differs from the last (the robot's look-up follows the latest "
        "EI, so a flickering EI moves its target at every message):",
        table(["OD", "seed", "stopped at y (m)", "at t (s)", "scans in look-up after",
               "EI changes per message after"], rows)])


def sensitivity(specs, root: Path, base: list[Corridor]) -> str:
    """Each statement's verdict with each chosen corridor value moved (seed 1 runs)."""
    runs = [s for s in specs if s.experiment == "corridor_sensitivity"]
    if not runs:
        return ""
    ods = sorted({float(s.od) for s in runs})
    seed = min(s.seed for s in runs)
    base_spec = [s for s in specs if s.experiment == "experiment2" and s.method == "model-guided"
                 and s.seed == seed and float(s.od) in ods]
    cases = {"as built": [measure(s, root) for s in base_spec]}
    for case in dict.fromkeys(s.target for s in runs):
        cases[case] = [measure(s, root) for s in runs if s.target == case]
    rows = [[case] + [f"{value}: {_word(ok)}" for value, ok in verdicts(rs)]
            for case, rs in cases.items()]
    header = ["case"] + [f"\"{st.quote[:40]}...\"" for st in STATEMENTS]
    return "\n\n".join([
        f"**Sensitivity of each verdict** (model-guided, seed {seed}, OD "
        + ", ".join(f"{od:g}" for od in ods) + "): the corridor as built, then each value that "
        "was chosen from an outcome sentence or that its source only brackets moved to an "
        "alternative (`SENSITIVITY` in `scenarios/generate.py`: the wall at 65 % (the earlier "
        "choice) and 100 % (plaster) of SICK's white, the bin at the earlier 40 %, the smooth "
        "metal's returned power x0.2 and x2, the bin a metre earlier and later).",
        table(header, rows)])
