"""FMI 2.0 to the letter, tested with FMUs nobody here wrote for this master: each instance's
messages are its own, and the failure names what the FMU said."""

import json
import subprocess
import zipfile

import pytest

from lidar_esc.cli import main

from .fmu_helpers import build_foreign

TALKER = """
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
    from pythonfmu.enums import Fmi2Status


    class NAME(Fmi2Slave):
        '''Logs one warning per step; at fail_at (if >= 0) it logs an error and raises.'''

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.y, self.fail_at = 0.0, -1.0
            self.register_variable(Real("y", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))
            self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))

        def do_step(self, t, h):
            self.log(f"NAME says hello at {t:.1f}", Fmi2Status.warning)
            if 0 <= self.fail_at <= t + 1e-9:  # (returning False would ask to stop)
                self.log(f"NAME breaks at {t:.1f} on purpose", Fmi2Status.error)
                raise RuntimeError("see the log")
            self.y = t + h
            return True
"""


@pytest.fixture(scope="module")
def talkers(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("talkers")
    return {name: build_foreign(tmp, name, TALKER.replace("NAME", name))
            for name in ("TalkerA", "TalkerB")}


def test_each_instance_logs_to_its_own_component(tmp_path, talkers, capsys):
    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {
        "a": {"fmu": str(talkers["TalkerA"])},
        "b": {"fmu": str(talkers["TalkerB"]), "parameters": {"fail_at": 1.0}}}}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 3.0,
                                                 "step": 0.1}))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "b at t=1" in err and "TalkerB breaks at 1.0 on purpose" in err
    failure = json.loads((out / "summary.json").read_text())["failure"]
    assert failure["component"] == "b" and "TalkerB breaks at 1.0" in failure["reason"]
    lines = (out / "fmu.log").read_text().splitlines()
    a = [line for line in lines if line.split()[1] == "a"]
    b = [line for line in lines if line.split()[1] == "b"]
    assert len(a) == 11 and all("TalkerA says hello" in line for line in a)  # steps to t=1.0
    assert len(b) == 13  # 11 greetings, its own error, and pythonfmu's report of the raise
    assert b[-2].startswith("t=1 b error [logStatusError] TalkerB breaks")
    assert " b fatal " in b[-1] and "TalkerA" not in " ".join(b)
    assert all(" warning [logStatusWarning] " in line for line in a)


@pytest.fixture(scope="module")
def stopper(tmp_path_factory):
    from .c_build import stopper_fmu

    return stopper_fmu(tmp_path_factory.mktemp("stopper"))


def test_an_fmu_that_asks_to_stop_ends_the_run_normally_as_a_c_host_does(
        tmp_path, stopper, talkers, capsys):
    """fmi2Discard with fmi2Terminated (FMI 2.0, 4.2.3): status terminated, exit 0, the last
    row at the end of the step that asked, as in an independent C host."""
    import csv

    from .c_build import STOPPER_GUID, host

    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {
        "stopper": {"fmu": str(stopper), "parameters": {"stop_at": 0.95}},
        "a": {"fmu": str(talkers["TalkerA"])}}}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 3.0,
                                                 "step": 0.1}))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(out)]) == 0
    assert "component stopper asked to stop" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "terminated" and summary["failure"]["component"] == "stopper"
    assert summary["failure"]["time_s"] == pytest.approx(1.0)
    with (out / "results.csv").open() as fh:
        mine = list(csv.DictReader(fh))
    assert float(mine[-1]["time"]) == pytest.approx(1.0) and len(mine) == 11
    # The hand-written FMU's printf-style message reached its own component, formatted.
    assert "stopper warning [logStatusWarning] stopper stepped to t=0.5" in \
        (out / "fmu.log").read_text()

    unzipped = tmp_path / "unzipped"
    zipfile.ZipFile(stopper).extractall(unzipped)
    subprocess.run([str(host(tmp_path)), str(unzipped), "Stopper", STOPPER_GUID, "3.0", "0.1",
                    str(tmp_path / "c.csv"), "r:3=0.95", "out:r:0:y"], check=True,
                   capture_output=True)
    with (tmp_path / "c.csv").open() as fh:
        theirs = list(csv.DictReader(fh))
    assert len(theirs) == len(mine)
    for a, b in zip(mine, theirs, strict=True):
        assert float(a["stopper.y"]) == pytest.approx(float(b["y"]), abs=1e-12)


def _two_stoppers(tmp_path, stopper, loop: bool) -> str:
    connections = ["s1.echo -> s2.u"] + (["s2.echo -> s1.u"] if loop else [])
    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {
        "s1": {"fmu": str(stopper)}, "s2": {"fmu": str(stopper)}},
        "connections": connections}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 1.0,
                                                 "step": 0.1, "parameters": {"s1.u": 0.5}}))
    return str(tmp_path / "s.yaml")


def test_initial_values_propagate_through_connections_in_initialization_mode(tmp_path,
                                                                             stopper):
    """s1.u = 0.5 gives s1.echo = 2 in Initialization Mode; s2's input is set from it before
    the t0 row, so s2.echo = 5 at t0, as FMPy and libcosim do (not 1, its value at u = 0)."""
    from cosim.run import simulate

    r = simulate(_two_stoppers(tmp_path, stopper, loop=False))
    assert r["s1.echo"][0] == 2.0 and r["s2.echo"][0] == 5.0
    assert (r["s2.echo"] == 5.0).all()


def test_an_initial_algebraic_loop_without_a_fixed_point_fails_at_t0(tmp_path, stopper,
                                                                      capsys):
    """u1 = 4 u1 + 3 by Gauss-Seidel passes diverges: the passes are bounded, and the system
    is refused as bad input before any file exists."""
    out = tmp_path / "out"
    assert main(["run", _two_stoppers(tmp_path, stopper, loop=True), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    from cosim.execution import MAX_INIT_PASSES

    assert "initialization failed" in err and f"did not settle in {MAX_INIT_PASSES} passes" in err
    assert not out.exists()


def test_checkpoints_are_refused_for_an_fmu_that_cannot_save_its_state(tmp_path, stopper,
                                                                      capsys):
    """The C Stopper declares no state support: --checkpoint-every is refused before the
    run (it used to fail mid-run with fmi2GetFMUstate's error)."""
    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {
        "stopper": {"fmu": str(stopper)}}}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 1.0,
                                                 "step": 0.1}))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.yaml"), "--checkpoint-every", "0.5", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "component stopper (Stopper.fmu) cannot save" in err
    assert not out.exists()


def test_a_variable_the_master_cannot_exchange_is_left_out_or_refused_by_name(tmp_path,
                                                                            capsys):
    """An FMI 3.0 Binary output: the default recording leaves it out; naming it is one line."""
    from cosim.run import simulate

    from .c_build import STOPPER3_MD, _package, stopper3_fmu

    stopper3_fmu(tmp_path)  # compiles Stopper3.so with its stubs
    md = STOPPER3_MD.replace(
        "  </ModelVariables>",
        '    <Binary name="blob" valueReference="9" causality="output" '
        'variability="discrete"/>\n  </ModelVariables>').replace(
        "  <ModelStructure>\n", '  <ModelStructure>\n    <Output valueReference="9"/>\n')
    fmu = _package(tmp_path / "Binary3.fmu", md, tmp_path / "Stopper3.so", "x86_64-linux",
                   "stopper_fmu3.c")
    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {"s3": {"fmu": str(fmu)}}}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 0.5,
                                                 "step": 0.1}))
    assert "s3.blob" not in simulate(tmp_path / "s.yaml")
    (tmp_path / "r.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 0.5,
                                                 "step": 0.1, "record": ["s3.blob"]}))
    assert main(["run", str(tmp_path / "r.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "s3.blob (Binary3.fmu) is a Binary variable" in err
