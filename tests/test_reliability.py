"""Bad input gives one clear line and exit 2; a failing component stops the run and keeps
everything before the fault."""

import json
import signal
import subprocess
import sys
import zipfile

import pytest

from lidar_esc.cli import main

from .fmu_helpers import FAULT, REPO, as_if_killed, build_foreign, ours
from .processes import PATIENCE, default_sigint, rows_written, stop_at, wait_stopped, wait_until


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    return build_foreign(tmp_path_factory.mktemp("faulty"), "Faulty", FAULT)


def write(tmp_path, fmu, stop=3.0, **params):
    (tmp_path / "sys.yaml").write_text(json.dumps(
        {"components": {"f": {"fmu": str(fmu), "parameters": params}}}))
    (tmp_path / "sc.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": stop,
                                                  "step": 0.1}))
    return tmp_path / "sc.yaml"


@pytest.mark.parametrize("mode, reason", [(0, "injected fault"), (2, "output y is nan")])
def test_a_failing_component_stops_the_run_and_keeps_the_rows_before(tmp_path, faulty, capsys,
                                                                       mode, reason):
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path, faulty, fail_at=1.0, mode=mode)), "--out", str(out)])
    assert code == 1
    err = capsys.readouterr().err
    assert "failed" in err and "f at t=1" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["failure"]["component"] == "f"
    assert summary["failure"]["time_s"] == pytest.approx(1.0, abs=0.11)
    assert reason in summary["failure"]["reason"]
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0] == "time,f.y"
    assert len(rows) == 1 + 11  # t = 0 and every step up to the fault at t = 1.0
    assert float(rows[-1].split(",")[1]) == pytest.approx(1.0)


def test_a_step_returning_false_asks_to_stop_and_the_run_ends_normally(tmp_path, faulty):
    """pythonfmu answers fmi2Discard with fmi2Terminated set: the FMU ends the simulation."""
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, faulty, fail_at=1.0, mode=1)), "--out",
                 str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "terminated" and summary["failure"]["component"] == "f"
    rows = (out / "results.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == pytest.approx(1.1) and len(rows) == 1 + 12


def test_a_rejected_parameter_is_an_input_error_with_nothing_written(tmp_path, faulty, capsys):
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, faulty, fail_at=-1.0)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rejected its parameters" in err
    assert "fail_at must be >= 0" in err
    assert not out.exists()


@pytest.mark.parametrize("setting, message", [
    # Declared ranges refuse a value before any FMU runs; the models refuse what FMI's ranges
    # cannot say (delta0 < delta1, names).
    ("sensor.od=-0.5", "-0.5 is outside the declared range [0, inf] of od"),
    ("sensor.od=1e999", "sensor.od: inf is not a finite Real"),
    ("sensor.visibility_m=-3", "-3 is outside the declared range [0, inf] of visibility_m"),
    ("sensor.reflectivity=11", "11 is outside the declared range [0, 10] of reflectivity"),
    ("sensor.target=cardboard", "unknown target 'cardboard'; valid targets: wooden_door"),
    ("sensor.layout=10:glass", "unknown target 'glass'"),
    ("esc.delta1=0.3", "delta0 < delta1"),
])
def test_our_components_reject_out_of_range_parameters(tmp_path, capsys, setting, message):
    ours()
    _assert_run_refused(tmp_path, capsys, ["--set", setting], message)


def _assert_run_refused(tmp_path, capsys, options: list[str], message: str) -> None:
    """`run default.yaml OPTIONS` exits 2 with one line holding MESSAGE and writes nothing."""
    out = tmp_path / "o"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--out", str(out),
                 *options]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def test_a_nan_od_in_a_scenario_file_is_rejected_before_the_run(tmp_path, capsys):
    ours()
    sc = tmp_path / "s.yaml"
    sc.write_text(f"system: {REPO / 'scenarios' / 'systems' / 'loop.yaml'}\n"
                  "stop_time: 2.0\nparameters: {sensor.od: .nan}\n")
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    assert "sensor.od: nan is not a finite Real" in capsys.readouterr().err


def test_unsafe_unreadable_and_non_zip_fmus_are_refused(tmp_path, faulty, capsys):
    evil = tmp_path / "evil.fmu"
    with zipfile.ZipFile(faulty) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../escape.txt", "x")
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    for fmu, expected in ((evil, "a '..' component; refusing it"), (text, "not a zip archive"),
                          (tmp_path / "missing.fmu", "not found")):
        out = tmp_path / f"out_{fmu.stem}"
        assert main(["run", str(write(tmp_path, fmu)), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert expected in err and len(err.splitlines()) == 1
        assert not out.exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_ends_cleanly_with_its_results(tmp_path, sig, children):
    ours()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "lidar_esc.cli", "run",
                             str(REPO / "scenarios" / "default.yaml"), "--stop-time", "100000",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)
    children.append(proc)
    wait_until(lambda: rows_written(out / "results.csv") >= 100, proc, "100 rows of results")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=PATIENCE)
    assert proc.returncode == 130, err  # interrupted, by SIGINT or SIGTERM
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) - 1 == summary["steps_done"] + 1
    assert b"Traceback" not in err


def _rss_mb() -> float:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS")) / 1024


def test_60_runs_in_one_process_keep_files_and_memory_flat(tmp_path, monkeypatch):
    """Every instance is freed and every extraction removed; memory grows only by the known
    per-instantiation leak of pythonfmu 0.7 (NTNU-IHB/PythonFMU#229), under 0.5 MB per run
    over the 40 runs after a 20-run warm-up."""
    import os
    import tempfile

    from cosim.run import run_scenario

    ours()
    doc = json.loads(json.dumps(__import__("yaml").safe_load(
        (REPO / "scenarios" / "default.yaml").read_text())))
    doc.pop("metrics")
    doc["system"] = str(REPO / "scenarios" / "systems" / "loop.yaml")
    sc = tmp_path / "s.yaml"
    sc.write_text(json.dumps(doc))

    private = tmp_path / "tmp"  # this test's own temporary folder: other tests run alongside
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))

    def leftovers():
        return [d for d in os.listdir(tempfile.gettempdir()) if d.startswith("cosim_")]

    before_dirs = set(leftovers())
    for i in range(60):
        s = run_scenario(sc, tmp_path / "r", stop_time=0.3, progress=False, plot=False,
                         overwrite=True)
        assert s["status"] == "completed"
        if i == 19:
            fds, rss = len(os.listdir("/proc/self/fd")), _rss_mb()
    assert len(os.listdir("/proc/self/fd")) == fds
    assert set(leftovers()) == before_dirs
    assert (_rss_mb() - rss) / 40 < 0.5


@pytest.mark.parametrize("params, events", [
    ({"carrier.x0": 4.0}, []),  # the target starts 6 m away, beyond the PSD's range
    ({"sensor.od": 1.9}, [{"t": 10.0, "set": {"sensor.od": 6.0}}]),  # nothing returns
])
def test_a_lidar_that_sees_nothing_never_crashes_the_loop(tmp_path, params, events):
    import csv

    from cosim.run import run_scenario

    ours()
    sc = tmp_path / "s.yaml"
    # Our supervisor (algorithm1's): the robot's nodes do nothing without a return, so their
    # carrier keeps its last command (tests/test_robot_behaviours.py).
    sc.write_text(json.dumps({"system": str(REPO / "scenarios" / "systems" / "loop.yaml"),
                              "stop_time": 40.0, "events": events, "metrics": "lidar-esc",
                              "parameters": {**params, "esc.method": "algorithm1"}}))
    s = run_scenario(sc, tmp_path / "o", progress=False, plot=False)
    assert s["status"] == "completed"
    assert 0.0 < s["metrics"]["valid_fraction"] < 1.0
    with open(tmp_path / "o" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    blind = [r for r in rows if r["sensor.valid"] == "0" and float(r["time"]) > 0]
    assert blind and all(r["esc.mode"] == "2" for r in blind)  # protection while blind
    if not events:
        assert rows[-1]["sensor.valid"] == "1"  # protection brought the target back in range


def test_a_killed_run_resumes_from_its_checkpoint_to_identical_results(tmp_path, children):
    """Also after a mid-run change of esc.method and pid.controller: the models, not the
    wrappers, hold what the change rebuilt, so the checkpoint carries it."""
    import yaml

    ours()
    doc = yaml.safe_load((REPO / "scenarios" / "default.yaml").read_text())
    doc["system"] = str(REPO / "scenarios" / "systems" / "loop.yaml")
    doc["events"].insert(0, {"t": 15.0, "set": {"esc.method": "improved",
                                                 "pid.controller": "pid"}})
    (tmp_path / "s.yaml").write_text(json.dumps(doc))
    sc = str(tmp_path / "s.yaml")
    # 240 s: the scenario's own length, its OD steps at 60, 120 and 180 s all after the resume
    assert main(["run", sc, "--stop-time", "240", "--out", str(tmp_path / "full")]) == 0
    part = tmp_path / "part"
    # It stops itself as it is about to put its second checkpoint in place: the first is
    # there, and 200 rows after it that the resumed run must replace.
    proc = subprocess.Popen([sys.executable, "-m", "lidar_esc.cli", "run", sc, "--stop-time", "240",
                             "--checkpoint-every", "20", "--out", str(part)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=stop_at("os.rename:.checkpoint.json.:2"))
    children.append(proc)
    wait_stopped(proc)
    proc.kill()  # SIGKILL: no handler runs, nothing is tidied up
    proc.wait()
    checkpoint = json.loads((part / "checkpoint.json").read_text())
    assert checkpoint["k_next"] == 200 and rows_written(part / "results.csv") == 401
    assert json.loads((part / "summary.json").read_text()) == {"status": "running"}
    assert main(["resume", str(part)]) == 0
    assert (part / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()
    full = json.loads((tmp_path / "full" / "summary.json").read_text())
    resumed = json.loads((part / "summary.json").read_text())
    assert resumed["metrics"] == full["metrics"] and resumed["status"] == "completed"


@pytest.mark.parametrize("payload", ["pickle", "class"])
def test_a_tampered_checkpoint_runs_no_code_and_changes_nothing(tmp_path, capsys, payload):
    """A model state naming code to run (an old-style pickle, or a class outside the FMU's own
    model package) is refused with one line; nothing runs and the results are untouched."""
    import base64
    import os
    import pickle

    ours()
    out = tmp_path / "run"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "25",
                 "--checkpoint-every", "10", "--out", str(out)]) == 0
    as_if_killed(out)
    marker = tmp_path / "PWNED"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    doc = json.loads((out / "checkpoint.json").read_text())
    state = json.loads(base64.b64decode(doc["fmu_states"]["esc"]))
    state["__model__"] = (base64.b64encode(pickle.dumps(Evil())).decode() if payload == "pickle"
                          else {"version": 1, "model": {"$obj": "os:system", "fields": {}}})
    doc["fmu_states"]["esc"] = base64.b64encode(json.dumps(state).encode()).decode()
    from cosim.checkpoint import body_digest

    doc["sha256"] = body_digest(doc)  # as a careful forger would: the FMU itself must refuse
    (out / "checkpoint.json").write_text(json.dumps(doc))
    before = (out / "results.csv").read_bytes()
    capsys.readouterr()
    assert main(["resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "component esc refused its saved state" in err
    assert not marker.exists() and (out / "results.csv").read_bytes() == before


def test_resume_without_a_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert main(["resume", str(tmp_path)]) == 2
    assert "no checkpoint to resume" in capsys.readouterr().err


BAD_SCENARIOS = [
    ("system: systems/loop.yaml\nstop_time: [1, 2\n", "line 3"),
    ("system: systems/loop.yaml\nstop_tme: 10\n", "did you mean 'stop_time'"),
    ("system: systems/loop.yaml\nstop_time: 10\nstep: 0\n", "'step' must be positive"),
    ("system: systems/loop.yaml\nstop_time: 10\nstep: -0.1\n", "'step' must be positive"),
    ("system: systems/loop.yaml\nstart_time: 5\nstop_time: 1\n", "must be after 'start_time'"),
    ("system: systems/loop.yaml\nstop_time: ten\n", "stop_time: must be a number"),
    ("system: systems/loop.yaml\nstop_time: 10\nparameters: {sensor.od: high}\n",
     "not a valid Real"),
    ("system: systems/loop.yaml\nstop_time: 10\nparameters: {sensr.od: 1}\n",
     "did you mean 'sensor'"),
    ("system: systems/loop.yaml\nstop_time: 10\nparameters: {sensor.odd: 1}\n",
     "did you mean 'od'"),
    ("system: systems/loop.yaml\nstop_time: 10\nstep: 20\n", "whole number of steps"),
    ("system: systems/loop.yaml\nstop_time: 19.95\nstep: 0.1\n", "whole number of steps"),
    ("system: systems/loop.yaml\nstop_time: 10\nseed: 1180591620717411303424\n",
     "seed: must be an integer in [0, 2^32)"),
    ("system: systems/loop.yaml\nstop_time: 10\nseed: 4294967297\n", "in [0, 2^32)"),
    ("system: systems/loop.yaml\nstop_time: 10\nseed: -1\n", "in [0, 2^32)"),
    ("system: systems/loop.yaml\nstop_time: 10\nstop_time: 20\n",
     "line 3: duplicate key 'stop_time' (first at line 2)"),
    ("system: systems/loop.yaml\nstop_time: 10\na: &a [x, x, x, x, x, x, x, x, x, x]\n"
     + "".join(f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
               for p, c in zip("abcdefg", "bcdefgh", strict=True))
     + "description: *h\n", "once its aliases are expanded"),
]


def test_yaml_1_2_floats_are_numbers_and_non_utf8_is_one_line(tmp_path, capsys):
    from cosim.scenario import load_scenario

    sc = tmp_path / "s.yaml"
    sc.write_text(f"system: {REPO / 'scenarios' / 'systems' / 'loop.yaml'}\n"
                  "stop_time: 1.0e1\nstep: 1e-1\nparameters: {sensor.od: 1e-1}\n")
    ours()
    s = load_scenario(sc)
    assert (s.stop_time, s.step, s.parameters[("sensor", "od")]) == (10.0, 0.1, 0.1)
    sc.write_bytes(b"system: loop.yaml\nstop_time: 10\ndescription: \xff\xfe\n")
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and f"{sc}: not UTF-8 text" in err


@pytest.mark.parametrize("option, expected", [
    (["--checkpoint-every", "inf"], "--checkpoint-every inf: must be positive and at most"),
    (["--checkpoint-every", "0"], "--checkpoint-every 0.0: must be positive"),
    (["--stop-time", "inf"], "--stop-time inf: must be a finite number"),
    (["--seed", str(2**70)], f"--seed {2**70}: must be an integer in [0, 2^32)"),
])
def test_bad_run_options_are_one_line(tmp_path, capsys, option, expected):
    ours()
    _assert_run_refused(tmp_path, capsys, option, expected)


def test_an_out_that_is_a_file_is_one_line_and_the_file_is_kept(tmp_path, capsys):
    ours()
    blocker = tmp_path / "results"
    blocker.write_text("mine")
    for out in (blocker, blocker / "sub"):
        assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "1",
                     "--out", str(out)]) == 2
        assert "is a file, not a folder" in capsys.readouterr().err
    assert blocker.read_text() == "mine"


@pytest.mark.parametrize("text, expected", BAD_SCENARIOS)
def test_bad_scenarios_get_one_line_naming_file_and_fix(tmp_path, capsys, text, expected):
    ours()
    sc = tmp_path / "bad.yaml"
    sc.write_text(text.replace("systems/loop.yaml",
                               str(REPO / "scenarios" / "systems" / "loop.yaml")))
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err and str(sc) in err, err
    assert not out.exists()
