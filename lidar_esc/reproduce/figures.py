"""Figures of the reproduction, in the style of thesis Figs. 5.7, 5.8, 5.11 to 5.16."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.figure import figure
from lidar_esc.plotting import EI_COLOURS


def _grid(n: int):
    cols = 4 if n > 4 else n
    rows = int(np.ceil(n / cols))
    fig = figure(figsize=(4 * cols, 2.8 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def fits(data: dict, path: Path, quantity: str) -> None:
    """Fig. 5.7 (intensity) or 5.8 (PN): collect data, our fit and the thesis's curve, per OD."""
    fig, axes = _grid(len(data))
    for ax, (od, d) in zip(axes, data.items(), strict=True):
        ax.plot(d["R"], d[quantity], ".", ms=2, color="#7fc7ff", label="simulated scans")
        grid = np.linspace(d["R"].min(), d["R"].max(), 200)
        ax.plot(grid, d["fit"](grid), "-", color="#08306b", label="fit")
        ax.plot(grid, d["thesis"](grid), "--", color="darkorange", label="thesis Table 5.%s"
                % ("1" if quantity == "I" else "2"))
        ax.set_title(f"OD {od:g}")
        ax.set_xlabel("R (m)")
        ax.set_ylabel(quantity)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def runs(panels: list[tuple[str, dict]], path: Path) -> None:
    """Figs. 5.11 to 5.16: R and R_ref over time per run, with the EI colour band on top,
    from the first step on."""
    if not panels:  # a subset (--ods, --targets) may hold none of the figure's runs
        return
    fig, axes = _grid(len(panels))
    for ax, (title, cols) in zip(axes, panels, strict=True):
        c = {k: v[1:] for k, v in cols.items()}  # the first row: start values, not results
        t = c["time"]
        ok = c["sensor.valid"] > 0
        ax.plot(t[ok], c["sensor.R"][ok], ".", ms=1.5, color="#7fc7ff")
        ax.plot(t, c["esc.R_ref"], "-", lw=0.8, color="#08306b")
        top = max(float(np.nanmax(c["sensor.R"])), float(np.nanmax(c["esc.R_ref"]))) + 0.1
        for ei, colour in EI_COLOURS.items():
            ax.fill_between(t, top, top + 0.15, where=c["ei.EI"] == ei, color=colour,
                            step="post")
        ax.set_ylim(0, top + 0.2)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("R, R_ref (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
