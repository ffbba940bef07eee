"""The master's extension points: a new algorithm and a new observer, each defined right here,
and the in-memory API."""

import csv
import json

import numpy as np
import pytest

from cosim.algorithms import ALGORITHMS, Algorithm, register
from cosim.observers import Observer
from cosim.run import SimulationFailedError, run_scenario, simulate

from .fmu_helpers import REPO, ours


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    ours()
    path = tmp_path_factory.mktemp("s") / "s.yaml"
    path.write_text(json.dumps({"system": str(REPO / "scenarios" / "systems" / "loop.yaml"),
                                "stop_time": 3.0, "step": 0.1,
                                "parameters": {"carrier.x0": 8.0}}))
    return path


class Reverse(Algorithm):
    """Gauss-Seidel against the dependency order: the carrier steps first."""

    name = "reverse-test"

    def order(self, default):
        return list(reversed(default))


class Peak(Observer):
    """Remembers the largest value of one column and counts the rows."""

    def __init__(self, column):
        self.column, self.rows, self.peak = column, 0, -np.inf

    def start(self, columns, n_steps):
        self.index = 1 + columns.index(self.column)

    def row(self, row):
        self.rows += 1
        self.peak = max(self.peak, row[self.index])


def test_a_new_algorithm_is_one_class_and_the_cli_offers_it(scenario, tmp_path):
    from lidar_esc.cli import build_parser

    register(Reverse)
    try:
        assert "reverse-test" in build_parser().parse_args(
            ["run", str(scenario), "--algorithm", "reverse-test"]).algorithm
        s = run_scenario(scenario, tmp_path / "r", algorithm="reverse-test", progress=False,
                         plot=False)
        assert s["status"] == "completed" and s["scenario"]["algorithm"] == "reverse-test"
        gs = simulate(scenario)
        rev = simulate(scenario, algorithm="reverse-test")
        assert not np.array_equal(gs["sensor.R"], rev["sensor.R"])  # another coupling order
        # the same loop, the speed law one R_d message (0.3 s of a 0.35 m/s approach) late
        np.testing.assert_allclose(gs["sensor.R"][-1], rev["sensor.R"][-1], atol=0.15)
    finally:
        ALGORITHMS.pop("reverse-test")


def test_a_new_observer_sees_every_row_of_a_run(scenario, tmp_path):
    peak = Peak("sensor.R")
    s = run_scenario(scenario, tmp_path / "o", observers=[peak], progress=False, plot=False)
    with open(tmp_path / "o" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert peak.rows == len(rows) == s["steps_done"] + 1
    assert peak.peak == max(float(r["sensor.R"]) for r in rows)


def test_simulate_returns_the_run_in_memory_as_the_files_have_it(scenario, tmp_path):
    arrays = simulate(scenario)
    run_scenario(scenario, tmp_path / "f", progress=False, plot=False)
    with open(tmp_path / "f" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert set(arrays) == set(rows[0])
    np.testing.assert_array_equal(arrays["esc.R_ref"], [float(r["esc.R_ref"]) for r in rows])


def test_simulate_raises_with_the_rows_before_a_failure(tmp_path):
    from .fmu_helpers import FAULT, build_foreign

    fmu = build_foreign(tmp_path, "Faulty", FAULT)
    (tmp_path / "sys.yaml").write_text(json.dumps(
        {"components": {"f": {"fmu": str(fmu), "parameters": {"fail_at": 1.0}}}}))
    (tmp_path / "sc.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 3.0}))
    with pytest.raises(SimulationFailedError, match="f failed at t=1") as err:
        simulate(tmp_path / "sc.yaml")
    assert err.value.results["time"][-1] == pytest.approx(1.0)
