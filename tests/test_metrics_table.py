"""A run's metrics from its results file (streaming, memory flat in run length) equal the
metrics from its rows in memory, value for value; a run keeps no rows in memory for them."""

import csv
import math

import numpy as np
import pytest

from cosim import safefs
from cosim.observers import ResultsTable
from cosim.scenario import load_scenario
from lidar_esc import metrics, metrics_table
from lidar_esc.replot import read_results as _read_folder
from tests.fmu_helpers import REPO

DEFAULT = REPO / "scenarios" / "default.yaml"
COLUMNS = ["time", "sensor.R", "sensor.valid", "sensor.I", "sensor.PN", "sensor.FOV", "esc.J",
           "esc.R_ref", "ei.EI", "esc.mode", "carrier.y"]


def read_results(path):
    """The in-memory columns of a results file, read as ``lidar-esc plot`` reads a run's."""
    with safefs.Folder.open(path.parent) as folder:
        return _read_folder(folder)


def _write(path, rng, n: int, valid_share: float, handover: bool, columns=COLUMNS):
    t = np.round(np.arange(n) * 0.1, 10)
    R = 2.0 + np.cumsum(rng.normal(0.0, 0.01, n)) + 0.3 * np.exp(-t / 20.0)
    valid = rng.random(n) < valid_share
    I = np.where(valid, np.round(rng.normal(900, 200, n)), 0.0)
    PN = np.where(valid, rng.integers(1, 21, n), 0).astype(float)
    FOV = np.where(valid, R * R * PN * 3.14 / 360.0, 0.0)
    mode = np.where(t > 30.0, 1, 0) if handover else np.zeros(n, int)
    data = {"time": t, "sensor.R": np.where(valid, R, 0.0), "sensor.valid": valid.astype(int),
            "sensor.I": I, "sensor.PN": PN, "sensor.FOV": FOV,
            "esc.J": rng.normal(10, 3, n), "esc.R_ref": R + 0.1, "ei.EI": rng.integers(0, 5, n),
            "esc.mode": mode, "carrier.y": np.zeros(n)}
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for k in range(n):
            w.writerow([repr(float(data[c][k])) if data[c].dtype.kind == "f" else
                        str(int(data[c][k])) for c in columns])
    return path


@pytest.mark.parametrize("n, valid_share, handover, applied", [
    (2401, 0.95, True, [{"t": 60.0, "set": {"sensor.od": 0.6}},
                        {"t": 120.0, "set": {"sensor.od": 1.3}}]),
    (3000, 0.5, False, []),
    (901, 0.0, True, [{"t": 10.0, "set": {"sensor.od": 1.9}}]),
    (1, 1.0, True, []),
])
def test_the_streamed_metrics_equal_the_in_memory_ones(tmp_path, monkeypatch, n, valid_share,
                                                       handover, applied):
    monkeypatch.setattr(metrics_table, "IN_MEMORY_ROWS", 0)  # the streaming passes, always
    scenario = load_scenario(DEFAULT)
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(n), n,
                  valid_share, handover)
    streamed = metrics_table.metrics_table(ResultsTable(path), scenario, applied)
    in_memory = metrics.metrics(read_results(path), scenario, applied)
    assert list(streamed) == list(in_memory)
    for key, value in in_memory.items():  # NaN-free: every value equal, None where None
        assert streamed[key] == value or (math.isnan(value) and math.isnan(streamed[key])), key


@pytest.mark.parametrize("in_memory_rows", [0, 50_000])
def test_without_a_mode_column_there_is_no_handover_and_a_narrow_record_gets_none(
        tmp_path, monkeypatch, in_memory_rows):
    monkeypatch.setattr(metrics_table, "IN_MEMORY_ROWS", in_memory_rows)
    scenario = load_scenario(DEFAULT)
    rng = np.random.default_rng(0)
    no_mode = [c for c in COLUMNS if c != "esc.mode"]
    path = _write(tmp_path / "a" / "results.csv", rng, 500, 0.9, True, no_mode)
    streamed = metrics_table.metrics_table(ResultsTable(path), scenario, [])
    assert streamed == metrics.metrics(read_results(path), scenario, [])
    assert streamed["handover_time_s"] is None
    narrow = _write(tmp_path / "b" / "results.csv", rng, 50, 0.9, True, ["time", "sensor.R"])
    assert "not_computed" in metrics_table.metrics_table(ResultsTable(narrow), scenario, [])


def test_a_short_run_reads_its_columns_in_one_pass_as_the_rows_in_memory(tmp_path,
                                                                          monkeypatch):
    """Up to IN_MEMORY_ROWS the metrics read the file once (not the streaming passes), into the
    arrays ``lidar-esc plot`` reads; a longer one streams."""
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(7), 1200, 0.9,
                  True)
    table, opened = ResultsTable(path), []
    monkeypatch.setattr(table, "_open", lambda: opened.append(1) or path.open(newline=""))
    names = ["time", *metrics.NEEDED, "esc.mode"]
    arrays, expected = table.arrays(names), read_results(path)
    for name in names:
        assert arrays[name].tobytes() == np.asarray(expected[name], float).tobytes(), name
    scenario = load_scenario(DEFAULT)
    opened.clear()
    assert metrics_table.metrics_table(table, scenario, []) == metrics.metrics(
        expected, scenario, [])
    assert len(opened) == 1  # its length was counted once, above; then one pass
    monkeypatch.setattr(metrics_table, "IN_MEMORY_ROWS", 1199)
    opened.clear()
    metrics_table.metrics_table(table, scenario, [])
    assert len(opened) > 3  # the streaming passes


def test_a_long_run_is_plotted_from_a_bounded_number_of_rows(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(metrics_table, "MAX_PLOT_ROWS", 100)
    monkeypatch.setattr(metrics, "plot", lambda cols, path, summary, y_span=None:
                        seen.update(rows=len(cols["time"]), y_span=y_span))
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(1), 1001, 0.9, True)
    metrics_table.plot_table(ResultsTable(path), tmp_path / "plot.png", {})
    assert seen == {"rows": 91, "y_span": 0.0}  # every 11th row of 1001


def test_a_run_keeps_no_rows_in_memory_for_its_metrics(tmp_path, monkeypatch):
    """The master hands a plug-in with metrics_table the results file, not a Collector."""
    import cosim.run

    class NoCollector:
        def __init__(self):
            raise AssertionError("a Collector was made")

    monkeypatch.setattr(cosim.run, "Collector", NoCollector)
    summary = cosim.run.run_scenario(DEFAULT, tmp_path / "run", stop_time=2.0,
                                     progress=False, plot=False)
    assert summary["status"] == "completed"
    assert summary["metrics"]["valid_fraction"] > 0.5
