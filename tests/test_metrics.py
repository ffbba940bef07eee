"""The lidar-esc metrics read a run's results file in three passes over its blocks: each value
is numpy's over the whole columns, bit for bit, whatever the blocks, whether the parsed blocks
are kept between the passes or the file is read again; a run keeps no rows in memory."""

import csv

import numpy as np
import pytest

from cosim import safefs
from cosim.observers import ColumnsTable, ResultsTable
from cosim.scenario import load_scenario
from lidar_esc import metrics, plotting
from lidar_esc.replot import read_results as _read_folder
from tests import metrics_reference
from tests.fmu_helpers import REPO

DEFAULT = REPO / "scenarios" / "default.yaml"
COLUMNS = ["time", "sensor.R", "sensor.valid", "sensor.I", "sensor.PN", "sensor.FOV", "esc.J",
           "esc.R_ref", "ei.EI", "esc.mode", "carrier.y"]


def read_results(path):
    """The in-memory columns of a results file, read as ``lidar-esc plot`` reads a run's."""
    with safefs.Folder.open(path.parent) as folder:
        return _read_folder(folder)


def _write(path, rng, n: int, valid_share: float, handover: bool, columns=COLUMNS, y=None):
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
            "esc.mode": mode, "carrier.y": np.zeros(n) if y is None else y(t)}
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for k in range(n):
            w.writerow([repr(float(data[c][k])) if data[c].dtype.kind == "f" else
                        str(int(data[c][k])) for c in columns])
    return path


def _same(got: dict, expected: dict) -> None:
    assert list(got) == list(expected)
    for key, value in expected.items():  # NaN-free: every value equal, None where None
        assert got[key] == value and type(got[key]) is type(value), key


@pytest.mark.parametrize("n, valid_share, handover, applied", [
    (2401, 0.95, True, [{"t": 60.0, "set": {"sensor.od": 0.6}},
                        {"t": 120.0, "set": {"sensor.od": 1.3}}]),
    (3000, 0.5, False, []),
    (901, 0.0, True, [{"t": 10.0, "set": {"sensor.od": 1.9}}]),
    (1, 1.0, True, []),
])
def test_the_metrics_are_numpys_over_the_whole_columns_whatever_the_blocks(
        tmp_path, monkeypatch, n, valid_share, handover, applied):
    scenario = load_scenario(DEFAULT)
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(n), n,
                  valid_share, handover)
    cols = read_results(path)
    expected = metrics_reference.summary(cols, metrics._Run(scenario, applied))
    _same(metrics.metrics(ResultsTable(path), scenario, applied), expected)
    _same(metrics.metrics(ColumnsTable(cols), scenario, applied), expected)
    monkeypatch.setattr(ResultsTable, "BLOCK", 7)  # blocks that cut every window
    monkeypatch.setattr(metrics, "KEEP_VALUES", 0)  # the file read again for each pass
    _same(metrics.metrics(ResultsTable(path), scenario, applied), expected)


def test_without_a_mode_column_there_is_no_handover_and_a_narrow_record_gets_none(tmp_path):
    scenario = load_scenario(DEFAULT)
    rng = np.random.default_rng(0)
    no_mode = [c for c in COLUMNS if c != "esc.mode"]
    path = _write(tmp_path / "a" / "results.csv", rng, 500, 0.9, True, no_mode)
    got = metrics.metrics(ResultsTable(path), scenario, [])
    _same(got, metrics_reference.summary(read_results(path), metrics._Run(scenario, [])))
    assert got["handover_time_s"] is None and got["settling_time_s"] is not None
    narrow = _write(tmp_path / "b" / "results.csv", rng, 50, 0.9, True, ["time", "sensor.R"])
    assert metrics.metrics(ResultsTable(narrow), scenario, []) == {
        "not_computed": "the run did not record sensor.valid, sensor.I, sensor.PN, sensor.FOV, "
                        "esc.J, esc.R_ref, ei.EI"}


CORRIDOR = REPO / "scenarios" / "experiment2" / "model-guided_corridor.yaml"


@pytest.mark.parametrize("scenario, y, columns, passed", [
    (CORRIDOR, lambda t: 0.1 * t + 0.025, COLUMNS, 88.8),  # y = 8.9 m (the metal's end) at 88.75 s
    (CORRIDOR, lambda t: np.minimum(0.1 * t, 8.85), COLUMNS, None),  # stops on the metal
    (CORRIDOR, lambda t: 0.1 * t, [c for c in COLUMNS if c != "carrier.y"], None),  # no y
    (DEFAULT, lambda t: 0.1 * t, COLUMNS, None),  # no corridor
])
def test_the_smooth_metal_is_passed_when_the_central_beam_reaches_the_next_segment(
        tmp_path, monkeypatch, scenario, y, columns, passed):
    """The corridor's metric is the report's "centre on wood/wall at" (models.corridor's
    segment views over the whole columns), whatever the blocks."""
    scenario = load_scenario(scenario)
    path = _write(tmp_path / "r" / "results.csv", np.random.default_rng(3), 1500, 0.9, True,
                  columns, y)
    expected = metrics_reference.summary(read_results(path), metrics._Run(scenario, []))
    assert expected["smooth_metal_passed_s"] == (None if passed is None
                                                 else pytest.approx(passed))
    monkeypatch.setattr(ResultsTable, "BLOCK", 7)
    _same(metrics.metrics(ResultsTable(path), scenario, []), expected)


def test_a_short_run_is_parsed_once_and_a_long_one_read_again_for_each_pass(tmp_path,
                                                                            monkeypatch):
    """Up to KEEP_VALUES the parsed blocks are kept for the three passes; beyond, each pass
    reads the file again, in memory that does not grow with it."""
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(7), 1200, 0.9,
                  True)
    scenario = load_scenario(DEFAULT)
    opened = []
    table = ResultsTable(path, lambda: opened.append(1) or path.open(newline=""))
    len(table)
    opened.clear()
    kept = metrics.metrics(table, scenario, [])
    assert len(opened) == 1
    monkeypatch.setattr(metrics, "KEEP_VALUES", 1200 * 10 - 1)  # the 10 columns read
    opened.clear()
    assert metrics.metrics(table, scenario, []) == kept
    assert len(opened) == 3


def test_a_long_run_is_plotted_from_a_bounded_number_of_rows(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(plotting, "MAX_PLOT_ROWS", 100)
    monkeypatch.setattr(plotting, "plot_run", lambda time, *a, y=None, **kw:
                        seen.update(rows=len(time), first=time[0], last=time[-1], y=y))
    path = _write(tmp_path / "results" / "results.csv", np.random.default_rng(1), 1001, 0.9, True)
    monkeypatch.setattr(ResultsTable, "BLOCK", 64)  # a block length that is no multiple of 11
    metrics.plot(ResultsTable(path), tmp_path / "plot.png", {})
    assert seen == {"rows": 91, "first": 0.0, "last": 99.0, "y": None}  # every 11th row


def test_a_run_keeps_no_rows_in_memory_for_its_metrics(tmp_path, monkeypatch):
    """The master hands the plug-in the results file, never a Collector."""
    import cosim.run

    class NoCollector:
        def __init__(self):
            raise AssertionError("a Collector was made")

    monkeypatch.setattr(cosim.run, "Collector", NoCollector)
    summary = cosim.run.run_scenario(DEFAULT, tmp_path / "run", stop_time=2.0,
                                     progress=False, plot=False)
    assert summary["status"] == "completed"
    assert summary["metrics"]["valid_fraction"] > 0.5
