"""Experiment II of the reproduction (thesis 5.3.2): the corridor, point by point."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce import figures
from lidar_esc.reproduce.checks import FAIL, NO_EVIDENCE, Check, table
from lidar_esc.reproduce.runs import METHODS, RunSpec
from models.corridor import segment_views
from models.model_guided import LateralHoldParams

COLUMNS = ["time", "carrier.x", "carrier.y", "esc.J", "ei.EI"]
LITTLE = 0.10  # "little response": J above J_abn for less than this share of the time in view
QUIET_ODS = (0.0, 0.6, 1.3)  # thesis: "OD=0, 0.6 and 1.3 had little responses" (smooth metal)
BIN_SEEN_S = (40.0, 50.0)  # thesis: "the LiDAR detected the garbage bin in 40s to 50s"


def _layout(spec: RunSpec) -> str:
    return yaml.safe_load(spec.scenario.read_text())["parameters"]["sensor.layout"]


def _views(spec: RunSpec, root: Path):
    c = an.columns(spec, root, COLUMNS)
    views = segment_views(c["time"], c["carrier.x"], c["carrier.y"], c["esc.J"], _layout(spec),
                          LateralHoldParams().J_stop)
    return c, views


def _per_od(specs, root, method, ods) -> dict[float, list]:
    return {od: [_views(s, root) for s in specs if s.experiment == "experiment2"
                 and s.method == method and s.od == f"{od:g}"] for od in ods}


def _first(views, material):
    return next(v for v in views if v.material == material)


def _med(values, missing: float = np.inf) -> float:
    """Median over seeds; a time that never came is inf, a share of no time in view nan."""
    return an.median([missing if v is None else v for v in values])


def _share(views) -> float:
    return _med([v.abnormal_fraction for v in views], missing=np.nan)


def _pct(value: float) -> str:
    return "-" if value != value else f"{value:.0%}"


def section(specs, root: Path, out: Path, ods) -> tuple[str, list[Check]]:
    if not any(s.experiment == "experiment2" for s in specs):
        return ("## 5. Experiment II (thesis 5.3.2): the corridor\n\nNo corridor runs for "
                "these seeds and ODs (its sweep file lists its own seeds)."), []
    hold = LateralHoldParams()
    parts = ["## 5. Experiment II (thesis 5.3.2): the corridor",
             f"White wall, the matte metal bin, the smooth metal door bottom and a wood/white-wall "
             f"mix along y. As on the robot the carrier moves along y at the scenario's lateral "
             f"speed once {hold.n} cost messages in a row are below {hold.J_go:g} in ESC mode, "
             f"and stops after {hold.n} above {hold.J_stop:g}. A segment is in view while any "
             "beam can hit it. Medians over the corridor seeds."]
    checks, rows = [], []
    per_method = {m: _per_od(specs, root, m, ods) for m in METHODS}
    for method, per_od in per_method.items():
        for od, runs in per_od.items():
            if not runs:
                continue
            bins = [_first(v, "matte_metal") for _, v in runs]
            metal = [_first(v, "smooth_metal") for _, v in runs]
            mix = [_first(v, "wood_wall_mix") for _, v in runs]
            stop = float(runs[0][0]["time"][-1])
            rows.append([method, f"{od:g}", an.fmt(_med([b.first_seen_s for b in bins])),
                         _pct(_share(bins)), an.fmt(_med([m.in_view_s for m in metal])),
                         _pct(_share(metal)),
                         an.fmt(_med([m.centre_reached_s for m in mix])),
                         f"{an.median([float(c['carrier.y'][-1]) for c, _ in runs]):.2f}"])
            if method != "model-guided":
                continue
            seen = _med([b.first_seen_s for b in bins])
            inside = BIN_SEEN_S[0] <= seen <= BIN_SEEN_S[1]
            checks.append(Check(
                f"corridor meets the bin at {BIN_SEEN_S[0]:g} to {BIN_SEEN_S[1]:g} s, OD {od:g}",
                f"{an.fmt(seen)} s", NO_EVIDENCE if inside else FAIL,
                "the bin's position was chosen from this statement (first seen near 45 s)"
                + ("" if inside else "; the loop's approach at this OD moves it out")))
            if od in QUIET_ODS:
                share = _share(metal)
                if share != share:
                    checks.append(Check(
                        f"smooth metal: J > J_abn under {LITTLE:.0%} of its time in view, OD "
                        f"{od:g}", "never in view", NO_EVIDENCE,
                        "the carrier never reached the smooth metal"))
                else:
                    checks.append(Check.of(
                        f"smooth metal: J > J_abn under {LITTLE:.0%} of its time in view, OD "
                        f"{od:g}", _pct(share), bool(share < LITTLE),
                        f"the lateral motion waits while J is above J_abn: "
                        f"{_med([m.in_view_s for m in metal]):.0f} s in view"))
                reach = _med([m.centre_reached_s for m in mix])
                checks.append(Check.of(
                    f"the carrier reaches the wood/wall mix before the stop, OD {od:g}",
                    f"{an.fmt(reach)} s of {stop:g} s", bool(reach < stop),
                    f"final y {an.median([float(c['carrier.y'][-1]) for c, _ in runs]):.2f} m"))
    parts.append(table(["method", "OD", "bin first seen (s)", "J > J_abn with bin in view",
                        "smooth metal in view (s)", "J > J_abn with it in view",
                        "centre on wood/wall at (s)", "final y (m)"], rows))
    parts.append(_comparison(per_method["model-guided"], ods))
    for method in METHODS:
        panels = [(f"OD {s.od}", an.columns(s, root, ["time", "sensor.R", "sensor.valid",
                                                      "esc.R_ref", "ei.EI"]))
                  for s in specs if s.experiment == "experiment2" and s.method == method
                  and s.seed == min(x.seed for x in specs if x.experiment == "experiment2")]
        figures.runs(panels, out / f"fig5_16_{method}.png")
        parts.append(f"![{method} in the corridor](fig5_16_{method}.png)")
    return "\n\n".join(parts), checks


def _comparison(per_od: dict[float, list], ods) -> str:
    """Section 5.3.2's statements next to what the model-guided runs show."""
    def share(od, material):
        return _share([_first(v, material) for _, v in per_od[od]])

    seen = {od: _med([_first(v, "matte_metal").first_seen_s for _, v in per_od[od]])
            for od in ods if per_od[od]}
    bin_hit = [f"{od:g}" for od in seen if share(od, "matte_metal") >= LITTLE]
    metal_hit = [f"{od:g}" for od in seen if share(od, "smooth_metal") >= LITTLE]
    lo, hi = min(seen.values()), max(seen.values())
    ei = {od: _ei_changes(per_od[od]) for od in seen}
    return "\n".join([
        "**Section 5.3.2, point by point (model-guided):**",
        f"- *\"the LiDAR detected the garbage bin in 40s to 50s\"*: first seen at "
        f"{an.fmt(lo)} to {an.fmt(hi)} s over the ODs (the bin's position was chosen for about "
        "45 s; the spread is the loop's own).",
        "- *\"in OD=0, 0.2 and 0.9 the first disturbance had a noticeable effect ... especially "
        "in OD=1.9 the mobile carrier oscillate much time\"*: J stays above J_abn for "
        f"{LITTLE:.0%} or more of the bin's time in view at OD "
        f"{', '.join(bin_hit) if bin_hit else 'none'}.",
        "- *\"OD=0, 0.6 and 1.3 had little responses to this disturbance\"* (the smooth metal): "
        f"J above J_abn for {LITTLE:.0%} or more of its time in view at OD "
        f"{', '.join(metal_hit) if metal_hit else 'none'}; "
        + ", ".join(f"OD {od:g} {_pct(share(od, 'smooth_metal'))}" for od in seen) + ".",
        "- *\"When the detection target changed, EI changed accordingly in most cases\"*: EI "
        "changes per run (median): " + ", ".join(f"OD {od:g} {n:g}" for od, n in ei.items())
        + "."])


def _ei_changes(runs) -> float:
    return an.median([float(np.count_nonzero(np.diff(c["ei.EI"][c["ei.EI"] > 0])))
                      for c, _ in runs])
