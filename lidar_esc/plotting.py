"""Run plots in the style of thesis Figs. 5.11 to 5.16."""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import numpy as np

EI_COLOURS = {0: "#bbbbbb", 1: "black", 2: "gold", 3: "green", 4: "red"}  # thesis 5.3


def plot_run(time: np.ndarray, R: np.ndarray, R_ref: np.ndarray, J: np.ndarray,
             EI: np.ndarray, path: str | Path | BinaryIO, title: str = "") -> None:
    """R (light blue *), R_ref (dark blue +), cost (orange triangles), EI band along the top;
    a PNG written to ``path`` (a file name, or a binary file such as ``io.BytesIO``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.5))
    valid = R > 0
    ax.plot(time[valid], R[valid], "*", ms=2.5, color="#7fc7ff", label="R (measured)")
    ax.plot(time, R_ref, "+", ms=3, color="#08306b", label="R_ref")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("range (m)")
    cost_ax = ax.twinx()
    cost_ax.plot(time[::5], J[::5], "^", ms=2.5, color="darkorange", label="cost J")
    cost_ax.set_ylabel("cost J")
    lo, hi = np.nanpercentile(J, [1, 99]) if len(J) else (0, 1)
    cost_ax.set_ylim(lo - 0.1 * (hi - lo + 1), hi + 0.1 * (hi - lo + 1))
    top = ax.get_ylim()[1]
    band = 0.04 * (top - ax.get_ylim()[0])
    for ei, colour in EI_COLOURS.items():
        ax.fill_between(time, top, top + band, where=EI == ei, color=colour, step="post")
    ax.set_ylim(top=top + band)
    lines = ax.get_legend_handles_labels()
    extra = cost_ax.get_legend_handles_labels()
    ax.legend(lines[0] + extra[0], lines[1] + extra[1], loc="lower right", fontsize=8)
    ax.set_title(title or "range regulation (EI band: black 1, yellow 2, green 3, red 4)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
