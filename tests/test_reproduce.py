import re

from lidar_esc.reproduce.report import reproduce
from lidar_esc.reproduce.runs import METHODS, run_matrix

# One OD that both the bands (Table 5.5's ODs) and the mismatch study (0.6, 1.5) run: every
# kind of run the report needs, once.
REDUCED = {"seeds": (1,), "ods": (0.6,), "targets": ("wooden_door",),
           "mismatch_cases": ("calibrated", "gain-1.2"), "starts": 1,
           "sensitivity_cases": ("wall-100%",), "corridor_draws": 1}


def test_reduced_reproduction_builds_a_report_with_numbers(tmp_path):
    """One OD, one seed, one band start: the report builds, every run exists, the tables
    hold numbers."""
    # one Dask worker: the report does not depend on how many ran the runs (tests/test_sweep.py
    # checks two local workers), and a second worker process costs its own start-up
    path, _ = reproduce(tmp_path, workers=1, log=lambda *_: None, **REDUCED)
    text = path.read_text()
    for section in ("## 1. Data fitting", "## 2. Off-line optimum", "## 3. EI classifier",
                    "## 4. Experiment I", "## 5. Experiment II", "## 6. Environment change",
                    "## 7. Model mismatch", "## 8. Discussion", "## Acceptance checks",
                    "### 4.1 The plant, identified", "### 4.2 Tables 5.5 to 5.9 as forecasts",
                    "### 4.3 The unknowns conditioned", "### 4.4 The model-guided rows, held out",
                    "### 4.5 The joint headline", "### 4.9 Which settling reading",
                    "### 4.10 What the in-experiment plant",
                    "statement by statement", "Sensitivity of each verdict",
                    "The canonical corridor as a forecast", "The canonical file itself",
                    "PN beyond Table 5.2's 4.5 m"):
        assert section in text, section
    assert "| 0.6 | gain-1.2 |" in text  # a mismatch row
    assert re.search(r"\| model-guided \| 1 \| [01] \((0|100)% \[\d+%, \d+%\]\) \|", text)
    _, specs = run_matrix(**REDUCED)
    assert {s.method for s in specs if s.experiment == "experiment1"} >= set(METHODS)
    for spec in specs:
        run = spec.directory(tmp_path)
        assert (run / "results.csv").exists() and (run / "summary.json").exists()
    assert {s.experiment for s in specs} >= {"bands", "corridor_sensitivity",
                                             "corridor_forecast", "corridor_canonical"}
    # the Table 5.5 forecast at OD 0.6: thesis, median [p10, p90], coverage, interval score,
    # runs in the printed interval, verdict
    settling = next(line for line in text.splitlines()
                    if line.startswith("| Table 5.5 | model-guided | 0.6 | 14 |"))
    assert re.search(r"\| 14 \| (\d+\.\d|never) \[\d+\.\d, (\d+\.\d|never)\] \| (yes|no|-) "
                     r"\| (\d+\.\d\d|never) \| \d+% \| (INSIDE|OUTSIDE|no evidence) \|",
                     settling), settling
    checks = [line for line in text.splitlines() if line.startswith("| ") and (
        "| PASS |" in line or "| FAIL |" in line or "| no evidence |" in line)]
    assert len(checks) > 20
    goal = [line for line in checks if "of the 48 entries" in line or "of 8 cells" in line
            or "median interval score" in line]
    assert len(goal) == 3 and all("| no evidence |" in line for line in goal)  # one OD ran
    failed = [line for line in checks if "| FAIL |" in line or "| no evidence |" in line]
    assert all(line.split("|")[-2].strip() for line in failed)  # each says why
    for fig in ("fig5_7_intensity.png", "fig5_8_pn.png", "fig_envchange.png",
                "fig5_11_wooden_door_improved.png", "fig5_16_model-guided.png"):
        assert (tmp_path / fig).stat().st_size > 5_000


def test_a_run_that_fails_stops_the_report_and_a_foreign_folder_is_kept(tmp_path, monkeypatch):
    """A failed run stops the report; a folder holding results that no reproduction wrote is
    refused, and kept as it was (it is not ours to empty)."""
    import json

    import pytest

    from cosim.errors import ConfigError
    from lidar_esc.reproduce import runs
    from lidar_esc.reproduce.runs import RunsFailedError

    bad = tmp_path / "bad.yaml"  # one run the sensor rejects at initialization
    bad.write_text(json.dumps({
        "base": str(runs.SWEEPS / "reproduce" / "../../experiment1/"
                    "model-guided_wooden_door_od0.yaml"),
        "grid": {"sensor.od": [1.9], "sensor.target": ["wooden_door", "cardboard"],
                 "method": {"model-guided": {"esc.method": "thesis-deployed"}}, "seed": [1]}}))
    monkeypatch.setattr(runs, "EXPERIMENTS", {"experiment1": (bad, "experiment1")})
    monkeypatch.setattr(runs, "TARGETS", ("wooden_door", "cardboard"))  # the bad file's
    stale = tmp_path / "out" / "experiment1" / "runs" / "an-old-run"
    stale.mkdir(parents=True)
    (stale / "summary.json").write_text("{}")
    with pytest.raises(ConfigError, match="no reproduction of this program wrote"):
        reproduce(tmp_path / "out", seeds=(1,), ods=(1.9,), targets=("wooden_door", "cardboard"),
                  workers=1, log=lambda *_: None)
    assert (stale / "summary.json").read_text() == "{}"
    with pytest.raises(RunsFailedError, match="1 of 2 runs did not complete.*cardboard"):
        reproduce(tmp_path / "new", seeds=(1,), ods=(1.9,), targets=("wooden_door", "cardboard"),
                  workers=1, log=lambda *_: None)
    assert not (tmp_path / "new" / "report.md").exists()


def test_the_mismatch_plan_covers_every_case_the_study_needs():
    _, specs = run_matrix(range(1, 11), ods=(0.6, 1.5), experiments=("mismatch",))
    sets = {s.target: dict(s.params) for s in specs}
    assert {float(v["sensor.reflectivity"]) for v in sets.values()
            if "sensor.reflectivity" in v} >= {0.3, 2.0}
    assert {float(v["sensor.gain"]) for v in sets.values() if "sensor.gain" in v} == {0.8, 1.2}
    assert {float(v["sensor.exponent_shift"]) for v in sets.values()
            if "sensor.exponent_shift" in v} == {-0.2, 0.2}
    assert {float(v["sensor.visibility_m"]) for v in sets.values()
            if "sensor.visibility_m" in v} == {3.0, 6.0, 12.0}
    assert any(v.get("ei.weights") == "lidar-esc" for v in sets.values())
    assert {s.method for s in specs} == set(METHODS) and {s.od for s in specs} == {"0.6", "1.5"}


def test_a_run_two_experiments_hold_is_made_once_and_both_read_it():
    """The mismatch study's nominal case is Experiment I's run (the same resolved scenario):
    the full matrix runs it once, under Experiment I, and the mismatch spec names that run."""
    from cosim.sweep.spec import load_sweep
    from lidar_esc.reproduce.runs import _identity, seeds_available

    jobs, specs = run_matrix(seeds_available())
    sweeps = {j.out: load_sweep(j.path) for j in jobs}
    made = {(j.out, p.run_id): (sweeps[j.out], p)
            for j in jobs for p in sweeps[j.out].runs if j.select(p)}
    assert {(s.folder, s.run_id) for s in specs} == set(made)  # every spec's run is made
    shared = [s for s in specs if s.folder != s.experiment and s.experiment == "mismatch"]
    assert len(shared) >= 10 and {s.folder for s in shared} == {"experiment1"}
    assert len(made) == len(specs) - len(shared)
    # the repeated run is the same run: its plan in the mismatch sweep resolves alike
    mismatch = sweeps["mismatch"]
    by_params = {(tuple(p.parameters.items()), p.seed): p for p in mismatch.runs}
    for s in shared:
        plan = by_params[(s.params, s.seed)]
        assert (s.folder, s.run_id) != ("mismatch", plan.run_id)
        assert _identity(mismatch, plan) == _identity(*made[(s.folder, s.run_id)])
