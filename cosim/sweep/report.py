"""A sweep's ``report.md``: what ran, what failed and why, and each metric against one axis.

The sweep file's ``report: {x, group, metrics}`` picks the axes; by default x is the first grid
axis with numeric values, the groups are the first other axis with several values, and every
numeric metric is shown. Each figure has the median over the remaining axes (seeds, start
ranges) as a line and every run as a dot, so the spread over seeds is visible too.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from cosim.execution import ENDED

MAX_DEFAULT_METRICS = 8


def _number(v) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, int | float) and math.isfinite(v):
        return float(v)
    return None


def _numeric(values) -> bool:
    values = list(values)
    return bool(values) and all(_number(v) is not None for v in values)


def choose_axes(result) -> tuple[str | None, str | None, list[str]]:
    sweep = result.sweep
    spec = sweep.report
    plans = sweep.runs
    distinct = {a: list(dict.fromkeys(str(p.axes.get(a)) for p in plans)) for a in sweep.axes}
    x = spec.get("x") or next((a for a in sweep.axes if a != "seed" and len(distinct[a]) > 1
                               and _numeric(p.axes.get(a) for p in plans)), None)
    group = spec.get("group") or next(
        (a for a in sweep.axes if a not in (x, "seed") and 1 < len(distinct[a]) <= 8
         and not _numeric(p.axes.get(a) for p in plans)), None)
    metrics = spec.get("metrics")
    if metrics is None:
        names = sorted({k for o in result.outcomes.values() for k, v in o["metrics"].items()
                        if _number(v) is not None})
        metrics = names[:MAX_DEFAULT_METRICS]
    return x, group, list(metrics)


def _is_time(metric: str) -> bool:
    """Durations (``*_s``): a missing value means the event never happened in the run."""
    return metric.endswith("_s")


def _series(result, x: str, group: str | None, metric: str):
    plans = {p.run_id: p for p in result.sweep.runs}
    data: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    missing = 0
    for run_id, o in result.outcomes.items():
        if o["status"] not in ENDED:
            continue
        raw = o["metrics"].get(metric)
        value = math.inf if raw is None and _is_time(metric) else _number(raw)
        xv = _number(plans[run_id].axes.get(x))
        if value is None or xv is None:
            missing += 1
            continue
        g = str(plans[run_id].axes.get(group)) if group else "all"
        data[g][xv].append(value)
    return data, missing


def _plot(data, x: str, metric: str, folder, name: str, horizon: float) -> None:
    from cosim.figure import figure

    fig = figure(figsize=(7, 4))
    ax = fig.subplots()
    for i, (g, by_x) in enumerate(sorted(data.items())):
        xs = sorted(by_x)
        colour = f"C{i}"
        jitter = (i - (len(data) - 1) / 2) * 0.01 * (max(xs) - min(xs) or 1)
        for xv in xs:
            finite = [v for v in by_x[xv] if math.isfinite(v)]
            never = len(by_x[xv]) - len(finite)
            ax.plot([xv + jitter] * len(finite), finite, ".", color=colour, alpha=0.35)
            if never:
                ax.plot([xv + jitter] * never, [horizon] * never, "x", color=colour, alpha=0.6)
        medians = [min(float(np.median(by_x[xv])), horizon) for xv in xs]
        ax.plot(xs, medians, "-o", color=colour, label=g)
    ax.set_xlabel(x)
    ax.set_ylabel(metric + (f" (x: never, drawn at {horizon:g} s)" if _is_time(metric) else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    folder.save_figure(name, fig, dpi=90)


def _fmt(v: float) -> str:
    return "never" if v == math.inf else f"{v:.3g}"


def _table(data, metric: str) -> list[str]:
    xs = sorted({xv for by_x in data.values() for xv in by_x})
    lines = [f"| {metric} | " + " | ".join(f"{xv:g}" for xv in xs) + " |",
             "|---|" + "---|" * len(xs)]
    for g, by_x in sorted(data.items()):
        cells = []
        for xv in xs:
            v = by_x.get(xv)
            cells.append(f"{_fmt(np.median(v))} ({_fmt(min(v))} to {_fmt(max(v))})" if v else "-")
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    return lines


def write_report(result, plot: bool = True, folder=None, figures: list | None = None) -> Path:
    """report.md and its figures, written in ``folder`` (the sweep's ``cosim.safefs.Folder``;
    by default ``result.out`` opened as one); the figures' names are added to ``figures``."""
    if folder is None:
        from cosim.safefs import Folder

        with Folder.open(result.out) as own:
            return write_report(result, plot, own, figures)
    sweep = result.sweep
    total = len(result.outcomes)
    done, not_run = result.ended(), result.count("not run")
    failed = total - done - not_run
    lines = [f"# Sweep {sweep.path.name}", ""]
    if sweep.description:
        lines += [sweep.description, ""]
    rate = f", {result.ran / result.wall_time_s:.2f} runs/s" if result.ran else ""
    lines += [f"Base scenario: `{sweep.base}`. Axes: {', '.join(sweep.axes)}.", "",
              f"{total} runs: {done} completed, {failed} failed"
              + (f", {not_run} not run (interrupted; the same command resumes)" if not_run
                 else "") + ". This invocation ran "
              f"{result.ran} of them on {result.workers} workers in {result.wall_time_s:.1f} s"
              f"{rate}; {len(result.skipped)} were complete already.", "",
              "Every run is in `runs/<run_id>/` (results.csv, summary.json); one row per run "
              "is in `summary.csv`.", ""]
    failures = [(r, o) for r, o in result.outcomes.items()
                if o["status"] not in (*ENDED, "not run")]
    if failures:
        lines += ["## Failed runs", "", "| run | status | reason |", "|---|---|---|"]
        for run_id, o in failures:
            reason = str((o.get("failure") or {}).get("reason", "")).replace("|", "/")
            lines.append(f"| {run_id} | {o['status']} | {reason} |")
        lines.append("")
    x, group, metrics = choose_axes(result)
    if x is None:
        lines += ["No numeric axis to plot against; see summary.csv.", ""]
    for metric in metrics if x else []:
        data, missing = _series(result, x, group, metric)
        if not data:
            continue
        lines += [f"## {metric} against {x}" + (f", per {group}" if group else ""), ""]
        note = "; 'never' means the run ended first" if _is_time(metric) else ""
        lines += [f"Median (min to max) over the other axes{note}:", ""]
        lines += _table(data, metric) + [""]
        if missing:
            lines += [f"{missing} completed runs have no value for it.", ""]
        if plot:
            name = re.sub(r"[^A-Za-z0-9_.+-]", "-", f"{metric}_vs_{x}.png")
            _plot(data, x, metric, folder, name, result.sweep.horizon)
            if figures is not None:
                figures.append(name)
            lines += [f"![{metric}]({name})", ""]
    folder.write_atomic("report.md", "\n".join(lines))
    return result.out / "report.md"
