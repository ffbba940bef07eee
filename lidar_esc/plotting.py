"""Run plots in the style of thesis Figs. 5.11 to 5.16."""

from __future__ import annotations

import math
from pathlib import Path
from typing import BinaryIO

import numpy as np

EI_COLOURS = {0: "#bbbbbb", 1: "black", 2: "gold", 3: "green", 4: "red"}  # thesis 5.3
EI_LABELS = {0: "no EI yet", 1: "EI 1", 2: "EI 2", 3: "EI 3", 4: "EI 4"}
MAX_PLOT_ROWS = 20_000  # 2,000 s at 10 Hz: every shorter run is plotted from every row
# How a title names the ESC presets: the deployed one is the thesis's model-guided method.
METHOD_LABELS = {"thesis-deployed": "model-guided (thesis-deployed)",
                 "algorithm1": "model-guided (thesis Algorithm 1)",
                 "thesis-0.5s": "model-guided (updates every 0.5 s)",
                 "esc-only": "ESC-only (the robot's)",
                 "esc-only-measured": "ESC-only (the robot's, started at the measured range)",
                 "no-lookup": "ESC without look-up",
                 "improved": "improved (Newton ESC)"}


def _setting(summary: dict, ref: str, default):
    """A variable's start value from a summary's resolved scenario."""
    resolved = summary.get("scenario") or {}
    comp, var = ref.split(".", 1)
    value = ((resolved.get("components") or {}).get(comp) or {}).get("parameters", {}).get(
        var, default)
    return (resolved.get("parameters") or {}).get(ref, value)


def plot_table(table, path: str | Path | BinaryIO, summary: dict) -> None:
    """The run plot from its results table (``cosim.observers.ResultsTable`` or
    ``ColumnsTable``) and its summary.json (so a finished run can be plotted again from its
    folder): the title, the OD at each change, carrier y for a corridor; every k-th row of a
    run longer than ``MAX_PLOT_ROWS``."""
    names = ["time", "sensor.R", "esc.R_ref", "esc.J", "ei.EI"]
    y_name = "carrier.y" if "carrier.y" in table.columns else None
    every = max(1, math.ceil(len(table) / MAX_PLOT_ROWS))
    kept, lo, hi, k = [], math.inf, -math.inf, 0
    for block in table.blocks([*names, *([y_name] if y_name else [])]):
        kept.append(block[(-k) % every::every])
        k += len(block)
        if y_name and len(block):
            lo, hi = min(lo, float(block[:, -1].min())), max(hi, float(block[:, -1].max()))
    data = np.concatenate(kept) if kept else np.zeros((0, len(names) + bool(y_name)))
    cols = dict(zip(names, data.T, strict=False))
    y = data[:, -1] if y_name else None
    od = _setting(summary, "sensor.od", 0.0)
    steps = [(ev["t"], float(ev["set"]["sensor.od"])) for ev in summary.get("applied") or []
             if "sensor.od" in ev["set"]]
    ods = " -> ".join(f"{x:g}" for x in [float(od), *(x for _, x in steps)])
    layout = _setting(summary, "sensor.layout", "")
    method = str(_setting(summary, "esc.method", "thesis-deployed"))
    where = "a corridor" if layout else _setting(summary, "sensor.target", "wooden_door")
    title = f"{METHOD_LABELS.get(method, method)} on {where}, OD {ods}"
    description = ((summary.get("scenario") or {}).get("description") or "").strip()
    moves = y is not None and k > 1 and hi - lo > 1e-6
    plot_run(cols["time"], cols["sensor.R"], cols["esc.R_ref"], cols["esc.J"], cols["ei.EI"],
             path, title=f"{description}\n{title}" if description else title,
             changes=[(t, f"OD {x:g}") for t, x in steps], y=y if (layout or moves) else None)


def plot_run(time: np.ndarray, R: np.ndarray, R_ref: np.ndarray, J: np.ndarray,
             EI: np.ndarray, path: str | Path | BinaryIO, title: str = "",
             changes: list[tuple[float, str]] = (), y: np.ndarray | None = None) -> None:
    """``run_figure``, saved as a PNG to ``path`` (a file name, or a binary file such as one
    the run opened in its locked folder)."""
    run_figure(time, R, R_ref, J, EI, title, changes, y).savefig(path, dpi=110)


def first_computed(values: np.ndarray) -> int:
    """The index of the first value that differs from the first one (a variable's start
    value); before it the component has not computed the variable yet: the ESC reports J = 0,
    its start value, until its first cost, a median of three scans (``models.model_guided``).
    0 for a variable that never changes."""
    changed = np.flatnonzero(np.asarray(values) != np.asarray(values)[:1])
    return int(changed[0]) if len(changed) else 0


def run_figure(time: np.ndarray, R: np.ndarray, R_ref: np.ndarray, J: np.ndarray,
               EI: np.ndarray, title: str = "", changes: list[tuple[float, str]] = (),
               y: np.ndarray | None = None):
    """R (light blue *), R_ref (dark blue +), cost (orange triangles), the EI band along the
    top with its key, a dashed line at each environment change (``changes``: time, label)
    and, for a run that moves along y (Experiment II), carrier y in a panel below.

    Start values are not drawn as data: the first row holds the components' start values,
    not results (R and R_ref are 0 until the first step), and J holds its start value until
    the ESC's first cost (``first_computed``)."""
    from matplotlib.patches import Patch

    from cosim.figure import figure

    k = max(1, first_computed(J))
    t_J, J = np.asarray(time)[k:], np.asarray(J)[k:]
    time, R, R_ref, EI = (np.asarray(a)[1:] for a in (time, R, R_ref, EI))
    rows = 2 if y is not None else 1
    fig = figure(figsize=(10, 4.8 + 1.6 * (rows - 1)))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False,
                        gridspec_kw={"height_ratios": [3, 1][:rows]})
    ax = axes[0][0]
    valid = R > 0
    ax.plot(time[valid], R[valid], "*", ms=2.5, color="#7fc7ff", label="R (measured)")
    ax.plot(time, R_ref, "+", ms=3, color="#08306b", label="R_ref")
    ax.set_ylabel("range (m)")
    cost_ax = ax.twinx()
    cost_ax.plot(t_J[::5], J[::5], "^", ms=2.5, color="darkorange", label="cost J")
    cost_ax.set_ylabel("cost J (1)")
    if len(J):
        lo, hi = np.nanpercentile(J, [1, 99])
        cost_ax.set_ylim(lo - 0.1 * (hi - lo + 1), hi + 0.1 * (hi - lo + 1))
    bottom, top = ax.get_ylim()
    band = 0.05 * (top - bottom)
    shown = sorted(set(EI.astype(int).tolist()))
    for ei in shown:
        ax.fill_between(time, top, top + band, where=EI == ei, color=EI_COLOURS.get(ei, "m"),
                        step="post")
    ax.set_ylim(bottom, top + band)
    for t, label in changes:
        ax.axvline(t, ls="--", lw=0.8, color="grey")
        ax.text(t, top, f"{label} ", rotation=90, va="top", ha="right", fontsize=7,
                color="dimgrey")
    handles, labels = ax.get_legend_handles_labels()
    extra, extra_labels = cost_ax.get_legend_handles_labels()
    keys = [Patch(color=EI_COLOURS.get(ei, "m"), label=EI_LABELS.get(ei, f"EI {ei}"))
            for ei in shown]
    # Beside the axes, never over the data.
    ax.legend(handles + extra + keys, labels + extra_labels + [k.get_label() for k in keys],
              loc="upper left", bbox_to_anchor=(1.09, 1.0), fontsize=8, frameon=False)
    ax.set_title(title or "range regulation")
    if y is not None:
        y_ax = axes[1][0]
        y_ax.plot(time, np.asarray(y)[1:], "-", lw=1.0, color="purple")
        y_ax.set_ylabel("carrier y (m)")
    axes[-1][0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig
