"""``lidar-esc plot RUN_DIR``: a finished run's plot again, from the files in its folder.

The run's folder is read and written through its descriptor (``cosim.safefs``): a planted link
is refused by name, and a file is replaced only if the run's own run.json lists it (plot.png,
vars.png) or, for ``--out FILE``, with ``--overwrite``; a folder another run is writing is
refused."""

from __future__ import annotations

import csv
import io
import math
from array import array
from pathlib import Path

import numpy as np

from cosim import outdir, safefs
from cosim.errors import ConfigError
from cosim.observers import ColumnsTable
from cosim.plugins import plugin

MAX_RESULTS_BYTES = 2 << 30  # a results.csv this large is plotted from a narrower --record
MAX_SUMMARY_BYTES = 64 << 20
MAX_UNIT = 40  # characters of a unit in an axis label
# Values read in all (rows x plotted columns), 8 bytes each as float64 columns: 512 MB.
MAX_VALUES = 1 << 26


def read_results(folder: safefs.Folder, wanted: list[str] | None = None
                 ) -> dict[str, np.ndarray]:
    """The folder's results.csv as columns of floats (a String value as NaN); ``wanted``
    limits them (time always comes). Read into float64 arrays, 8 bytes a value, at most
    ``MAX_VALUES`` of them."""
    path = folder.path / "results.csv"
    st = folder.lstat("results.csv")
    if st is None:
        raise ConfigError(f"{path}: no results.csv here; is this a run's folder?")
    if not folder.is_file("results.csv"):
        raise safefs.planted(path, "not a regular file")
    if st.st_size > MAX_RESULTS_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_RESULTS_BYTES >> 30} GB; plot --vars of it")
    try:
        with folder.open_file("results.csv", "r") as fh:
            reader = csv.reader(fh)
            header = next(reader, [])
            if not header or header[0] != "time":
                raise ConfigError(f"{path}: its header does not start with 'time'; not a "
                                  "results.csv")
            keep = list(range(len(header))) if wanted is None else [0] + [
                _column(header, name, path) for name in wanted]
            columns = _columns(reader, header, keep, path)
    except csv.Error as exc:
        raise ConfigError(f"{path}: not a results.csv ({exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text, so not a results.csv") from None
    return {header[i]: np.frombuffer(col, dtype=float) if len(col) else np.zeros(0)
            for i, col in zip(keep, columns, strict=True)}


def _columns(reader, header: list[str], keep: list[int], path: Path) -> list[array]:
    columns = [array("d") for _ in keep]
    rows_at_most = MAX_VALUES // len(keep)
    for row in reader:
        if len(row) != len(header):
            continue
        if len(columns[0]) >= rows_at_most:
            raise ConfigError(f"{path}: more than {rows_at_most} rows of {len(keep)} columns "
                              f"({MAX_VALUES} values) to plot; plot fewer with --vars")
        for col, i in zip(columns, keep, strict=True):
            col.append(_number(row[i]))
    return columns


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _column(header: list[str], name: str, path: Path) -> int:
    if name not in header:
        from cosim.errors import suggest

        raise ConfigError(f"{path}: no column {name!r}" + suggest(name, header[1:], "columns"))
    return header.index(name)


def replot(run: Path, variables: list[str] | None = None, out: str | None = None,
           overwrite: bool = False) -> Path:
    """The run's own plot (its metrics plug-in, from results.csv and summary.json), or
    ``variables`` against time; a PNG, into the run's folder or to ``out``."""
    run = Path(run)
    if outdir.busy(run):
        raise ConfigError(f"{run}: a run is writing there (it holds the folder's lock); plot "
                          "it once it ends")
    try:
        folder = safefs.Folder.open(run)
    except OSError as exc:
        raise ConfigError(f"{run}: not a run's folder ({exc.strerror})") from None
    with folder:
        from cosim.checkpoint import read_json

        if variables:
            units = (read_json(folder, "summary.json", "summary", "move it away to plot "
                               "without units").get("units")
                     if folder.is_file("summary.json") else None)
            png = _plot_vars(read_results(folder, variables), units)
            return _write(folder, "vars.png", out, png, overwrite)
        summary = read_json(folder, "summary.json", "summary",
                            "plot --vars works without one")
        name = (summary.get("scenario") or {}).get("metrics")
        if not name or not isinstance(name, str):
            raise ConfigError(f"{run}: the scenario names no metrics plug-in, so it has no plot "
                              "of its own; use --vars")
        png = io.BytesIO()
        _plugin(name, run).plot(ColumnsTable(read_results(folder)), png, summary)
        return _write(folder, "plot.png", out, png.getvalue(), overwrite)


def _plugin(name: str, run: Path):
    from cosim.errors import brief
    from cosim.plugins import names

    if name not in names():
        raise ConfigError(f"{run / 'summary.json'}: scenario.metrics names {brief(name)}, a "
                          f"plug-in not installed here (installed: {', '.join(names()) or 'none'})"
                          "; install it, or plot with --vars")
    return plugin(name)


def _write(folder: safefs.Folder, name: str, out: str | None, png: bytes,
           overwrite: bool) -> Path:
    """Into the run's folder (replacing only a file its run.json lists), or to ``out``."""
    if out is None:
        run = outdir.is_run_folder(folder)
        own = run and name in outdir.run_files(
            outdir.read_marker(folder, outdir.MARKER, "a run's run.json"))
        path = _put(folder, name, png, own or overwrite, "--out FILE, or --overwrite")
        if run:
            outdir.created(folder, name)  # the run's own now: replaced by the next plot
        return path
    target = Path(out)
    if target.suffix.lower() != ".png":
        raise ConfigError(f"--out {out}: the plot is a PNG; name a .png file")
    outdir.check_path(target.parent)
    try:
        parent = safefs.Folder.open(target.parent)
    except OSError as exc:
        raise ConfigError(f"--out {out}: its folder cannot be opened ({exc.strerror})") from None
    with parent:
        return _put(parent, target.name, png, overwrite, "--overwrite, or another --out")


def _put(folder: safefs.Folder, name: str, data: bytes, replace: bool, fix: str) -> Path:
    path = folder.path / name
    st = folder.lstat(name)
    if st is not None and not folder.is_file(name):
        raise safefs.planted(path, "a symbolic link" if path.is_symlink() else
                             "not a regular file")
    if st is not None and not replace:
        raise ConfigError(f"{path}: exists, and this program did not write it for this run; "
                          f"add {fix}")
    folder.write_atomic(name, data)
    return path


def _plot_vars(cols: dict[str, np.ndarray], units: dict | None = None) -> bytes:
    png = io.BytesIO()
    vars_figure(cols, units).savefig(png, format="png", dpi=110)
    return png.getvalue()


def vars_figure(cols: dict[str, np.ndarray], units: dict | None = None):
    """Each column against time, labelled with its unit (``units``: the run summary's). The
    first row holds the components' start values, not results, so it is not drawn."""
    from cosim.figure import envelope, figure

    names = [c for c in cols if c != "time"]
    fig = figure(figsize=(10, 1.6 + 1.6 * len(names)))
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)
    units = units if isinstance(units, dict) else {}
    for ax, name in zip(axes[:, 0], names, strict=True):
        ax.plot(*envelope(cols["time"][1:], cols[name][1:]), "-", lw=1.0)
        unit = units.get(name)
        # a column's name and unit are text from the files, never mathtext
        ax.set_ylabel(_label(name, unit if isinstance(unit, str) else None), parse_math=False)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def _label(name: str, unit: str | None) -> str:
    """'sensor.R (m)'."""
    return f"{name} ({unit[:MAX_UNIT]})" if unit else name
