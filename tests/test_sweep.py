"""Sweeps on a real dask.distributed cluster: two worker processes, resume, failed and crashed
runs, and agreement with a single run."""

import csv
import glob
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from cosim.errors import ConfigError
from cosim.run import run_scenario
from cosim.sweep.runner import run_sweep
from cosim.sweep.spec import load_sweep
from lidar_esc.cli import main

from .fmu_helpers import FAULT, REPO, build_foreign, ours
from .processes import PATIENCE, default_sigint, stop_at, wait_until

BASE = REPO / "scenarios" / "experiment1" / "model-guided_wooden_door_od1.3.yaml"
METHODS = """
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
    improved: {esc.method: improved, pid.controller: pid}
"""


def sweep_file(tmp_path, body: str, name: str = "sweep.yaml"):
    path = tmp_path / name
    path.write_text(body)
    return path


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    return build_foreign(tmp_path_factory.mktemp("faulty"), "Faulty", FAULT)


@pytest.fixture(scope="module")
def faulty_base(tmp_path_factory, faulty):
    d = tmp_path_factory.mktemp("faulty_scenario")
    (d / "sys.yaml").write_text(json.dumps({"components": {"f": {"fmu": str(faulty)}}}))
    (d / "sc.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 2.0,
                                           "step": 0.1}))
    return d / "sc.yaml"


def loop_sweep(tmp_path, stop=20, methods=METHODS):
    return sweep_file(tmp_path, f"""
base: {BASE}
stop_time: {stop}
grid:
  sensor.od: [0.6, 1.9]
{methods}
random:
  seed: 5
  per: [sensor.od]
  axes:
    carrier.x0: {{uniform: [6.5, 8.5]}}
""")


# --- the sweep file ---------------------------------------------------------------------------
def test_the_grid_is_the_product_and_random_draws_are_shared_and_reproducible(tmp_path):
    ours()
    path = sweep_file(tmp_path, f"""
base: {BASE}
grid:
  sensor.od: [0.0, 0.6, 1.9]
{METHODS}
  seed: [1, 2, 3, 4]
random: {{seed: 9, per: [seed], axes: {{carrier.x0: {{uniform: [6.0, 9.0]}}}}}}
""")
    sweep = load_sweep(path)
    assert len(sweep.runs) == 3 * 2 * 4
    assert sweep.axes == ["sensor.od", "method", "seed", "carrier.x0"]
    by_seed: dict[int, set[float]] = {}
    for run in sweep.runs:
        by_seed.setdefault(run.seed, set()).add(run.parameters["carrier.x0"])
        assert 6.0 <= run.parameters["carrier.x0"] <= 9.0
    # one start range per seed, the same for every OD and method; different across seeds
    assert all(len(v) == 1 for v in by_seed.values())
    assert len({next(iter(v)) for v in by_seed.values()}) == 4
    again = load_sweep(path)
    assert [r.run_id for r in again.runs] == [r.run_id for r in sweep.runs]
    assert len({r.run_id for r in sweep.runs}) == len(sweep.runs)
    improved = [r for r in sweep.runs if r.axes["method"] == "improved"][0]
    assert improved.parameters["esc.method"] == "improved"
    assert improved.parameters["pid.controller"] == "pid"



def test_run_ids_follow_the_values_and_the_shared_settings(tmp_path):
    ours()
    body = f"""base: {BASE}
stop_time: STOP
grid:
  sensor.od: ODS
  seed: [1, 2]
random: {{seed: 3, per: [sensor.od], axes: {{carrier.x0: {{uniform: [6.0, 9.0]}}}}}}
"""

    def ids(stop, ods):
        path = sweep_file(tmp_path, body.replace("STOP", stop).replace("ODS", ods))
        return {(r.axes["sensor.od"], r.seed): (r.run_id, r.parameters["carrier.x0"])
                for r in load_sweep(path).runs}

    first = ids("60", "[0.6, 1.3]")
    # reordering or extending a grid list keeps the other runs and their draws
    assert {k: v for k, v in ids("60", "[1.9, 1.3, 0.6]").items() if k[0] != 1.9} == first
    # another stop time (or base scenario) is another run
    other = ids("61", "[0.6, 1.3]")
    assert all(other[k][0] != first[k][0] and other[k][1] == first[k][1] for k in first)


def test_random_draws_that_repeat_are_named(tmp_path):
    ours()
    path = sweep_file(tmp_path, f"""base: {BASE}
grid: {{sensor.od: [0.6]}}
random: {{samples: 5, axes: {{sensor.target: {{choice: [wooden_door, white_paper]}}}}}}
""")
    with pytest.raises(ConfigError, match="random draws repeat"):
        load_sweep(path)


@pytest.mark.parametrize("body, expected", [
    ("grid: {sensor.odd: [0.6]}", "has no variable 'odd'; did you mean 'od'"),
    ("grid: {sensor.od: 0.6}", "grid.sensor.od must be a non-empty list"),
    ("grid: {seed: [1, 2.5]}", "grid.seed must be a list of integers"),
    ("grid: {methd: {a: {esc.method: improved}}, sensor.od: [0.6]}\nextra: 1",
     "unknown key 'extra'"),
    ("grid: {sensor.od: [0.6]}\nrandom: {axes: {carrier.x0: {uniformm: [6, 9]}}}",
     "did you mean 'uniform'"),
    ("grid: {sensor.od: [0.6]}\nrandom: {per: [sede], axes: {carrier.x0: {uniform: [6, 9]}}}",
     "not a grid axis"),
    ("grid: {sensor.od: [0.6]}\nrandom: {axes: {carrier.x0: {uniform: [9, 6]}}}",
     "low bound must be below"),
    ("grid: {sensor.od: [0.6, 0.6]}", "same values"),
    ("grid: {sensor.target: [wooden_door, 3]}\nreport: {x: od}", "report.x names 'od'"),
])
def test_bad_sweep_files_get_one_line_naming_file_and_key(tmp_path, capsys, body, expected):
    ours()
    path = sweep_file(tmp_path, f"base: {BASE}\n{body}\n")
    with pytest.raises(ConfigError, match=expected):
        load_sweep(path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_missing_base_scenario_is_named(tmp_path, capsys):
    path = sweep_file(tmp_path, "base: nowhere.yaml\ngrid: {seed: [1]}\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "base: nowhere.yaml does not exist" in capsys.readouterr().err


# --- FMU instances reused between runs ---------------------------------------------------
def test_reused_instances_give_the_same_results_as_fresh_ones(tmp_path):
    from cosim.instances import InstancePool

    ours()
    kw = {"stop_time": 30, "progress": False, "plot": False}
    run_scenario(BASE, tmp_path / "fresh", seed=3, **kw)
    with InstancePool() as pool:
        for name, seed in (("a", 3), ("b", 4), ("c", 3)):
            run_scenario(BASE, tmp_path / name, seed=seed, instances=pool, **kw)
        assert pool.instantiated == 5  # once per FMU; preflight and runs reuse them
    fresh = (tmp_path / "fresh" / "results.csv").read_bytes()
    assert (tmp_path / "a" / "results.csv").read_bytes() == fresh
    assert (tmp_path / "c" / "results.csv").read_bytes() == fresh  # after a different run
    assert (tmp_path / "b" / "results.csv").read_bytes() != fresh


def test_an_instance_that_failed_is_not_reused(tmp_path, faulty_base):
    from cosim.instances import InstancePool

    kw = {"progress": False, "plot": False}
    with InstancePool() as pool:
        ok = run_scenario(faulty_base, tmp_path / "ok", sets=["f.fail_at=9"], instances=pool,
                          **kw)
        assert ok["status"] == "completed" and pool.instantiated == 1
        bad = run_scenario(faulty_base, tmp_path / "bad", sets=["f.fail_at=1"], instances=pool,
                           **kw)
        assert bad["status"] == "failed" and pool.instantiated == 1
        again = run_scenario(faulty_base, tmp_path / "again", sets=["f.fail_at=9"],
                             instances=pool, **kw)
        assert again["status"] == "completed" and pool.instantiated == 2  # a new instance
    assert (tmp_path / "again" / "results.csv").read_bytes() == \
        (tmp_path / "ok" / "results.csv").read_bytes()


# --- running on dask ------------------------------------------------------------------------
def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_a_sweep_on_two_local_workers_equals_single_runs_and_resumes(tmp_path, monkeypatch):
    ours()
    path, out = loop_sweep(tmp_path), tmp_path / "out"
    private = tmp_path / "tmp"  # the workers' own temporary folder: no other process uses it
    private.mkdir()
    monkeypatch.setenv("TMPDIR", str(private))
    monkeypatch.setattr(tempfile, "tempdir", None)
    result = run_sweep(path, out, workers=2, progress=False)
    # the workers' extracted FMUs are gone with the workers
    assert not glob.glob(f"{private}/cosim_pool_*")
    assert result.workers == 2 and result.ran == 4
    assert result.count("completed") == 4
    pids = {o["worker_pid"] for o in result.outcomes.values()}
    assert len(pids) == 2 and os.getpid() not in pids  # really two other processes
    # FMUs are instantiated once per worker, then reset between its runs
    for pid in pids:
        created = [o["instances_created"] for o in result.outcomes.values()
                   if o["worker_pid"] == pid]
        assert max(created) == 5
    rows = _rows(out / "summary.csv")
    assert len(rows) == 4
    assert {"sensor.od", "method", "carrier.x0", "settling_time_s", "final_mean_cost"} <= set(
        rows[0])
    assert all(r["status"] == "completed" and r["final_mean_cost"] for r in rows)
    assert (out / "report.md").read_text().count("![") >= 1
    # each run equals the same run alone through `lidar-esc run`, byte for byte
    plan = load_sweep(path).runs[3]
    single = tmp_path / "single"
    sets = [f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"
            for k, v in plan.parameters.items()]
    run_scenario(BASE, single, sets=sets, stop_time=20, progress=False, plot=False)
    assert (single / "results.csv").read_bytes() == \
        (out / "runs" / plan.run_id / "results.csv").read_bytes()

    # resume: nothing to do, nothing touched
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("summary.json")}
    again = run_sweep(path, out, workers=2, progress=False)
    assert again.ran == 0 and again.count("completed") == 4
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # a run that never finished (no summary) and one that failed are run again, only they
    runs = sorted((out / "runs").iterdir())
    (runs[0] / "summary.json").unlink()
    failed = json.loads((runs[1] / "summary.json").read_text())
    failed["status"] = "failed"
    (runs[1] / "summary.json").write_text(json.dumps(failed))
    third = run_sweep(path, out, workers=2, progress=False)
    assert third.ran == 2 and third.count("completed") == 4
    assert (runs[2] / "summary.json").stat().st_mtime_ns == stamps[runs[2] / "summary.json"]
    assert [r["final_mean_cost"] for r in _rows(out / "summary.csv")] == \
        [r["final_mean_cost"] for r in rows]


def test_failed_and_crashed_runs_are_recorded_and_lose_nothing_else(tmp_path, faulty_base,
                                                                    capsys):
    path = sweep_file(tmp_path, f"""
base: {faulty_base}
grid:
  f.mode: [0, 3]
  f.fail_at: [1.0, 5.0]
""")
    out = tmp_path / "out"
    code = main(["sweep", str(path), "--out", str(out), "--workers", "2", "--quiet"])
    assert code == 1  # some runs failed
    rows = {(r["f.mode"], r["f.fail_at"]): r for r in _rows(out / "summary.csv")}
    assert len(rows) == 4
    # fail_at 5 s is after the 2 s run: both modes complete
    assert rows[("0", "5.0")]["status"] == rows[("3", "5.0")]["status"] == "completed"
    assert rows[("0", "1.0")]["status"] == "failed"
    assert "injected fault" in rows[("0", "1.0")]["failure"]
    assert rows[("3", "1.0")]["status"] == "failed"
    assert "worker process died" in rows[("3", "1.0")]["failure"]
    # the raising run kept its rows up to the fault; the crashed one has a summary saying why
    raised = out / "runs" / rows[("0", "1.0")]["run_id"]
    assert len((raised / "results.csv").read_text().splitlines()) == 1 + 11
    crashed = json.loads((out / "runs" / rows[("3", "1.0")]["run_id"] / "summary.json")
                         .read_text())
    assert crashed["status"] == "failed" and "died" in crashed["failure"]["reason"]
    report = (out / "report.md").read_text()
    assert "## Failed runs" in report and "injected fault" in report
    # resuming retries exactly the two failed runs
    result = run_sweep(path, out, workers=2, progress=False)
    assert result.ran == 2 and result.count("failed") == 2


def test_the_repository_sweeps_load_with_their_documented_sizes():
    ours()
    sweeps = REPO / "scenarios" / "sweeps"
    robustness = load_sweep(sweeps / "robustness.yaml")
    assert len(robustness.runs) == 7 * 2 * 3 * 10
    starts = {r.seed: r.parameters["carrier.x0"] for r in robustness.runs}
    assert all(r.parameters["carrier.x0"] == starts[r.seed] for r in robustness.runs)
    assert all(1.0 <= 10.0 - x <= 4.0 for x in starts.values())  # 1 to 4 m from the target
    assert len(load_sweep(sweeps / "bench40.yaml").runs) == 40


def test_the_report_counts_a_run_that_never_settled_as_never_not_as_missing(tmp_path):
    from cosim.sweep.report import write_report
    from cosim.sweep.runner import SweepResult
    from cosim.sweep.spec import RunPlan, Sweep

    plans = [RunPlan(f"r{i}", {"sensor.od": od, "seed": i}, {"sensor.od": od}, i)
             for i, od in enumerate((0.6, 0.6, 0.6, 1.9))]
    settle = [5.0, None, None, 2.0]  # two of three OD 0.6 runs never settled
    outcomes = {p.run_id: {"status": "completed", "failure": None, "wall_time_s": 1.0,
                           "metrics": {"settling_time_s": v, "final_mean_cost": 1.0}}
                for p, v in zip(plans, settle, strict=True)}
    sweep = Sweep(tmp_path / "s.yaml", tmp_path / "b.yaml", None, ["sensor.od", "seed"], plans,
                  {"x": "sensor.od", "metrics": ["settling_time_s"]}, "", 300.0)
    text = write_report(SweepResult(sweep, tmp_path, outcomes, 4, 1.0, 2)).read_text()
    assert "| all | never (5 to never) | 2 (2 to 2) |" in text
    assert (tmp_path / "settling_time_s_vs_sensor.od.png").exists()


def test_ctrl_c_keeps_what_finished_and_the_same_command_resumes(tmp_path, children):
    import signal

    ours()
    path = sweep_file(tmp_path, f"""base: {BASE}
stop_time: 20
grid: {{sensor.od: [0.6, 1.9], seed: [1, 2, 3, 4, 5, 6]}}
""")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "lidar_esc.cli", "sweep", str(path), "--out", str(out),
           "--workers", "2"]
    # Each worker process stops itself as it starts its second run (as it writes that run's
    # run.json, through its temporary file), so Ctrl-C always finds runs done and runs to do,
    # however fast the machine. (results.csv is opened again after a run: its metrics read it.)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=REPO, preexec_fn=default_sigint,
                            env=stop_at("open:.run.json.:2"))
    children.append(proc)
    wait_until(lambda: len(_completed(out)) >= 2, proc, "two completed runs")
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    os.killpg(proc.pid, signal.SIGCONT)
    _, err = proc.communicate(timeout=PATIENCE)
    assert proc.returncode == 130
    assert "Traceback" not in err and "the same command resumes them" in err
    rows = _rows(out / "summary.csv")
    assert len(rows) == 12 and {r["status"] for r in rows} <= {"completed", "not run"}
    assert any(r["status"] == "not run" for r in rows)
    # every run that finished (before Ctrl-C, or while the cluster closed) is kept
    kept = _completed(out)
    assert len(kept) >= 2
    # and summary.csv says the same as the run folders, down to the runs that were running
    assert kept == {r["run_id"] for r in rows if r["status"] == "completed"}
    again = run_sweep(path, out, workers=2, progress=False)
    assert again.count("completed") == 12
    assert set(again.skipped) == kept and again.ran == 12 - len(kept)


def test_a_cluster_teardown_race_does_not_fail_a_finished_sweep(capsys):
    """distributed can raise while a nanny restarts a crashed worker during close."""
    from cosim.sweep.runner import _close_cluster

    class Racing:
        def close(self):
            raise AssertionError("can only join a started process")

    _close_cluster(Racing())
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "can only join a started process" in err


def _completed(out: Path) -> set[str]:
    """The run folders whose summary says completed (a running run's says running)."""
    done = set()
    for summary in (out / "runs").glob("*/summary.json"):
        try:
            if json.loads(summary.read_text()).get("status") == "completed":
                done.add(summary.parent.name)
        except json.JSONDecodeError:
            pass  # being replaced this instant
    return done
