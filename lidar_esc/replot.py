"""``lidar-esc plot RUN_DIR``: a finished run's plot again, from the files in its folder."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from cosim.errors import ConfigError
from cosim.plugins import plugin

MAX_RESULTS_BYTES = 2 << 30  # a results.csv this large is plotted from a narrower --record


def read_results(path: Path, wanted: list[str] | None = None) -> dict[str, np.ndarray]:
    """results.csv as columns of floats; ``wanted`` limits them (time always comes)."""
    if not path.is_file():
        raise ConfigError(f"{path}: no results.csv here; is this a run's folder?")
    if path.stat().st_size > MAX_RESULTS_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_RESULTS_BYTES >> 30} GB; plot --vars of it")
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, [])
        if not header or header[0] != "time":
            raise ConfigError(f"{path}: its header does not start with 'time'; not a results.csv")
        keep = list(range(len(header))) if wanted is None else [0] + [
            _column(header, name, path) for name in wanted]
        rows = [[float(row[i]) for i in keep] for row in reader if len(row) == len(header)]
    data = np.array(rows, dtype=float).reshape(-1, len(keep))
    return {header[i]: data[:, j] for j, i in enumerate(keep)}


def _column(header: list[str], name: str, path: Path) -> int:
    if name not in header:
        from cosim.errors import suggest

        raise ConfigError(f"{path}: no column {name!r}" + suggest(name, header[1:], "columns"))
    return header.index(name)


def replot(run: Path, variables: list[str] | None = None, out: str | None = None) -> Path:
    """The run's own plot (its metrics plug-in, from results.csv and summary.json), or
    ``variables`` against time."""
    if variables:
        target = Path(out) if out else run / "vars.png"
        _plot_vars(read_results(run / "results.csv", variables), target)
        return target
    try:
        summary = json.loads((run / "summary.json").read_text())
    except (OSError, ValueError):
        raise ConfigError(f"{run}: no readable summary.json; plot --vars works without one"
                          ) from None
    name = (summary.get("scenario") or {}).get("metrics")
    if not name:
        raise ConfigError(f"{run}: the scenario names no metrics plug-in, so it has no plot of "
                          "its own; use --vars")
    target = Path(out) if out else run / "plot.png"
    plugin(name).plot(read_results(run / "results.csv"), target, summary)
    return target


def _plot_vars(cols: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [c for c in cols if c != "time"]
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 1.6 + 1.6 * len(names)), sharex=True,
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        ax.plot(cols["time"], cols[name], "-", lw=1.0)
        ax.set_ylabel(name)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
