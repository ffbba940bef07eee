"""Run plots in the style of thesis Figs. 5.11 to 5.16."""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import numpy as np

EI_COLOURS = {0: "#bbbbbb", 1: "black", 2: "gold", 3: "green", 4: "red"}  # thesis 5.3
EI_LABELS = {0: "no EI yet", 1: "EI 1", 2: "EI 2", 3: "EI 3", 4: "EI 4"}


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
