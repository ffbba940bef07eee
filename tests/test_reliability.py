"""Bad input gives one clear line and exit 2; a failing component stops the run and keeps
everything before the fault."""

import json
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from cosim.cli import main

from .fmu_helpers import REPO, build_foreign, ours

FAULT = """
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


    class Faulty(Fmi2Slave):
        '''y = t; at fail_at it raises (mode 0), returns fmi2Discard (1) or outputs NaN (2).'''

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.y, self.fail_at, self.mode = 0.0, 1.0, 0
            self.register_variable(Real("y", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))
            self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.tunable))

        def exit_initialization_mode(self):
            if self.fail_at < 0:
                raise ValueError("fail_at must be >= 0")

        def do_step(self, t, h):
            self.y = t + h
            if t + 1e-9 >= self.fail_at:
                if self.mode == 0:
                    raise RuntimeError("injected fault")
                if self.mode == 1:
                    return False
                self.y = float("nan")
            return True
"""


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    return build_foreign(tmp_path_factory.mktemp("faulty"), "Faulty", FAULT)


def write(tmp_path, fmu, stop=3.0, **params):
    (tmp_path / "sys.yaml").write_text(json.dumps(
        {"components": {"f": {"fmu": str(fmu), "parameters": params}}}))
    (tmp_path / "sc.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": stop,
                                                  "step": 0.1}))
    return tmp_path / "sc.yaml"


@pytest.mark.parametrize("mode, reason", [(0, "injected fault"), (1, "fmi2DoStep"),
                                          (2, "output y is nan")])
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


def test_a_rejected_parameter_is_an_input_error_with_nothing_written(tmp_path, faulty, capsys):
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, faulty, fail_at=-1.0)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rejected its parameters" in err
    assert "fail_at must be >= 0" in err
    assert not out.exists()


def test_our_components_reject_out_of_range_parameters(tmp_path, capsys):
    ours()
    sc = REPO / "scenarios" / "default.yaml"
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--set", "sensor.od=-0.5"]) == 2
    assert "OD must be >= 0" in capsys.readouterr().err
    assert main(["run", str(sc), "--out", str(out), "--set", "esc.delta0=2.0"]) == 2
    assert "delta0 < delta1" in capsys.readouterr().err
    assert not out.exists()


def test_unsafe_unreadable_and_non_zip_fmus_are_refused(tmp_path, faulty, capsys):
    evil = tmp_path / "evil.fmu"
    with zipfile.ZipFile(faulty) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../escape.txt", "x")
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    for fmu, expected in ((evil, "unsafe paths"), (text, "not a zip archive"),
                          (tmp_path / "missing.fmu", "not found")):
        out = tmp_path / f"out_{fmu.stem}"
        assert main(["run", str(write(tmp_path, fmu)), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert expected in err and len(err.splitlines()) == 1
        assert not out.exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_ends_cleanly_with_its_results(tmp_path, sig):
    ours()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run",
                             str(REPO / "scenarios" / "default.yaml"), "--stop-time", "100000",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while not (out / "results.csv").exists() or (out / "results.csv").stat().st_size < 20_000:
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) - 1 == summary["steps_done"] + 1
    assert b"Traceback" not in err
