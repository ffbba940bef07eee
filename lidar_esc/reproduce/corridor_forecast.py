"""The canonical corridor as a forecast (Experiment II, thesis 5.3.2): in what share of the
draws of what the thesis does not give does the carrier pass the smooth metal?

The canonical file (``scenarios/experiment2/model-guided_corridor.yaml``) runs one point of
those unknowns; ``corridor_forecast.yaml`` draws them (its comments cite each range), and
``corridor_canonical.yaml`` runs the file as it is. A draw passes when the central beam reaches
the segment after the smooth metal within the run (the metric ``smooth_metal_passed_s``)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lidar_esc.metrics import PASSED
from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce.checks import table
from lidar_esc.reproduce.forecast import wilson
from models.corridor import last_move, segment_after
from models.model_guided import ModelGuidedParams, esc_preset
from models.sensor import SensorParams

METRIC = "smooth_metal_passed_s"
Z95 = 1.96  # the Wilson interval's 95 %: the standard normal's 0.975 quantile
_S = SensorParams()
# The drawn unknowns: their name, unit, and the value a scenario that does not set them has.
UNKNOWNS = {"esc.dither_phase": ("dither phase", " rad", ModelGuidedParams().dither_phase),
            "sensor.psd_limit_m": ("PSD limit", " m", _S.psd_range_limit_m),
            "sensor.intensity_noise": ("intensity noise", "", _S.intensity_noise_frac),
            "sensor.gain": ("plant gain", "", _S.response_gain)}
NOT_RUN = ("esc-only",)  # presets corridor_forecast.yaml leaves out: lateral_never_starts


@dataclass(frozen=True)
class Draw:
    """One corridor run: its method, its unknowns, when it passed the smooth metal (None:
    never), and if not, where (y, t) its lateral motion stopped for good (None: never moved;
    ``moving``: it was still moving when the run ended), its OD and the material of the
    segment after the smooth metal."""

    method: str
    seed: int
    values: dict[str, float]
    passed_s: float | None
    stop: tuple[float, float] | None = None
    moving: bool = False
    od: float = 0.0
    after: str = ""


def measure(spec, root: Path) -> Draw:
    summary = an.summary(spec, root)
    passed = summary["metrics"].get(METRIC)
    params = summary["scenario"]["parameters"]  # the run's resolved settings
    stop, moving = None, False
    if passed is None:
        c = an.columns(spec, root, ["time", "carrier.y"])
        k = last_move(c["carrier.y"])
        stop = None if k is None else (float(c["carrier.y"][k]), float(c["time"][k]))
        moving = k is not None and k == len(c["time"]) - 1
    # An unknown the run did not set has its FMU's start value, the models' default.
    values = {k: float(params.get(k, v[2])) for k, v in UNKNOWNS.items()}
    after = segment_after(str(params.get("sensor.layout", "")), PASSED)
    return Draw(spec.method, spec.seed, values, None if passed is None else float(passed), stop,
                moving, float(params.get("sensor.od", 0.0)), after.material if after else "")


def lateral_never_starts(preset: str) -> bool:
    """No cost starts this ESC preset's lateral motion (esc-only: the robot's
    ESC_only/twist.py has its callback_J commented out), so it passes in no draw."""
    return not math.isfinite(esc_preset(preset).lateral.J_go)


def _range(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.1f} ({v.min():.1f} to {v.max():.1f})" if len(v) else "-"


def shares(draws: list[Draw]) -> list[list[str]]:
    """Per method: draws, passing with its Wilson 95 % interval, when the passing ones passed,
    and of the others how many never moved, how many were still moving at the end, and where
    the rest stopped (median, min to max)."""
    rows = []
    for method in dict.fromkeys(d.method for d in draws):
        ds = [d for d in draws if d.method == method]
        n, k = len(ds), sum(d.passed_s is not None for d in ds)
        lo, hi = wilson(k / n, n, Z95)
        failed = [d for d in ds if d.passed_s is None]
        stopped = [d.stop for d in failed if d.stop is not None and not d.moving]
        rows.append([method, n, f"{k} ({k / n:.0%} [{lo:.0%}, {hi:.0%}])",
                     _range([d.passed_s for d in ds if d.passed_s is not None]),
                     sum(d.stop is None for d in failed), sum(d.moving for d in failed),
                     f"{len(stopped)}: y {_range([s[0] for s in stopped])} m, "
                     f"t {_range([s[1] for s in stopped])} s" if stopped else "0"])
    return rows


def _split(draws: list[Draw], key: str, mid: float) -> tuple[list[bool], list[bool]]:
    """Passed or not, for the draws with the unknown at or below ``mid`` and above it."""
    return ([d.passed_s is not None for d in draws if d.values[key] <= mid],
            [d.passed_s is not None for d in draws if d.values[key] > mid])


def halves(draws: list[Draw]) -> tuple[str, list[str], list[list[str]]]:
    """Per drawn unknown: its range over the draws, and per method the draws passing with the
    unknown in the lower and in the upper half of that range; and a sentence naming the
    unknown whose halves differ most (over all methods' draws)."""
    methods = list(dict.fromkeys(d.method for d in draws))
    rows, gaps = [], {}
    for key, (label, unit, _) in UNKNOWNS.items():
        v = np.array([d.values[key] for d in draws])
        if np.ptp(v) == 0.0:
            continue
        mid = 0.5 * (v.min() + v.max())
        row = [label, f"{v.min():.3g} to {v.max():.3g}{unit}"]
        for m in methods:
            low, up = _split([d for d in draws if d.method == m], key, mid)
            row.append(f"{sum(low)} of {len(low)} / {sum(up)} of {len(up)}")
        rows.append(row)
        low, up = _split(draws, key, mid)
        passing = [d.values[key] for d in draws if d.passed_s is not None]
        if low and up and passing:
            gaps[label] = (np.mean(low) - np.mean(up), low, up, f"{mid:.3g}{unit}",
                           f"{min(passing):.3g} to {max(passing):.3g}{unit}")
    head = ["unknown", "drawn"] + [f"{m}: lower / upper half" for m in methods]
    return _most(draws, gaps), head, rows


def _most(draws: list[Draw], gaps: dict) -> str:
    """The sentence naming the unknown whose halves' pass shares differ most, if one does."""
    if not any(d.passed_s is not None for d in draws):
        return "No draw passes, so no drawn unknown separates passing draws from the others."
    widest = max((abs(g[0]) for g in gaps.values()), default=0.0)
    top = [label for label, g in gaps.items() if abs(g[0]) == widest]
    if widest == 0.0 or len(top) > 1:
        return ("No one drawn unknown separates the passing draws from the others: "
                + ("every half passes alike." if widest == 0.0 else
                   f"{' and '.join(top)} split them alike."))
    _, low, up, mid, passing = gaps[top[0]]
    return (f"The {top[0]} splits the draws most: {sum(low)} of {len(low)} pass at or below "
            f"{mid}, {sum(up)} of {len(up)} above it; the passing draws' {top[0]} lies in "
            f"{passing}.")


def canonical_sentence(draw: Draw, share: float | None) -> str:
    """The canonical file's own run named as one draw of the forecast (``share``: its
    method's share of draws passing; None: no draw of its method)."""
    values = ", ".join(f"{UNKNOWNS[k][0]} {v:g}{UNKNOWNS[k][1]}" for k, v in draw.values.items())
    passed = draw.passed_s is not None
    if passed:
        outcome = f"passes the smooth metal at {draw.passed_s:.1f} s"
    elif draw.stop is None:
        outcome = "never starts its lateral motion"
    elif draw.moving:
        outcome = (f"is still moving along the corridor when the run ends, at y = "
                   f"{draw.stop[0]:.2f} m, before the smooth metal ends")
    else:
        outcome = (f"stops its lateral motion for good at y = {draw.stop[0]:.2f} m, "
                   f"t = {draw.stop[1]:.1f} s, before the smooth metal ends")
    head = (f"The canonical file itself ({values}, seed {draw.seed}) is one such draw: "
            f"{draw.method} {outcome}")
    if share is None:
        return f"{head}; no draw of {draw.method} was run to compare it with."
    same = share if passed else 1.0 - share
    word = "passing" if passed else "not passing"
    verdict = (f"every draw shares its outcome ({word})" if same == 1.0 else
               f"{same:.0%} of the draws share its outcome ({word}), so the file's outcome "
               "alone is no verdict on the corridor")
    return f"{head}; {verdict}."


def paragraph(draws: list[Draw], canonical: Draw | None) -> str:
    """The report's text from the measured draws (pure: the tests give it numbers)."""
    n = max(Counter(d.method for d in draws).values())
    ods = ", ".join(f"{od:g}" for od in sorted({d.od for d in draws}))
    after = " or ".join(f"`{a}`" for a in dict.fromkeys(d.after for d in draws)) or "segment"
    header = ["method", "draws", "pass the smooth metal [95 %]", "passed at (s)",
              "never moved laterally", "still moving at the end", "stopped for good at"]
    parts = [
        "**The canonical corridor as a forecast.** The canonical file runs one point of what "
        f"the thesis does not give; `corridor_forecast.yaml` draws {n} points per method at "
        f"OD {ods} from the same start (the noise seed, "
        + ", ".join(label for label, _, _ in UNKNOWNS.values())
        + ": each range with its source in the file), the same draws for each method. A draw "
        f"passes when the central beam reaches the {after} past the smooth metal within "
        "the run (`smooth_metal_passed_s`); the share passing with its Wilson 95 % interval, "
        "and of the others those that never moved along the corridor, those still moving when "
        "the run ended and where the rest stopped (median, min to max):",
        table(header, shares(draws))]
    drawn = {d.method for d in draws}
    skipped = [m for m in NOT_RUN if m not in drawn and lateral_never_starts(m)]
    if skipped:
        parts.append(", ".join(skipped) + " is not run: its speed law never starts the lateral "
                     "motion (the robot's `ESC_only/twist.py` has its `callback_J` commented "
                     "out), so it passes in no draw, by construction.")
    if canonical is not None:
        same = [d for d in draws if d.method == canonical.method]
        share = sum(d.passed_s is not None for d in same) / len(same) if same else None
        parts.append(canonical_sentence(canonical, share))
    most, head, rows = halves(draws)
    if rows:  # a reduced reproduction's single draw varies no unknown
        parts += ["Draws passing with each unknown in the lower and the upper half of its "
                  "drawn range:", table(head, rows), most]
    return "\n\n".join(parts)


def section(specs, root: Path) -> str:
    draws = [measure(s, root) for s in specs if s.experiment == "corridor_forecast"]
    if not draws:
        return ""
    canonical = [measure(s, root) for s in specs if s.experiment == "corridor_canonical"]
    return paragraph(draws, canonical[0] if canonical else None)
