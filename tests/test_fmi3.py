"""FMI 3.0 co-simulation FMUs in the master, next to FMI 2.0 ones: foreign ones (pythonfmu3,
and hand-written C) and our own five as FMI 3.0 builds of the same wrappers."""

import json
import subprocess
import textwrap

import numpy as np
import pytest

from lidar_esc.cli import main

GAIN3 = """
    from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32


    class Gain3(Fmi3Slave):
        '''y = k u + n + 1, an FMI 3.0 co-simulation FMU built with pythonfmu3.'''

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.time, self.u, self.n, self.y, self.k = 0.0, 0.0, 0, 1.0, 3.0
            self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                           variability=Fmi3Variability.continuous))
            self.register_variable(Float64("u", causality=Fmi3Causality.input,
                                           variability=Fmi3Variability.continuous))
            self.register_variable(Int32("n", causality=Fmi3Causality.input,
                                         variability=Fmi3Variability.discrete))
            self.register_variable(Float64("y", causality=Fmi3Causality.output,
                                           variability=Fmi3Variability.continuous))
            self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.tunable))

        def do_step(self, current_time, step_size):
            self.y = self.k * self.u + self.n + 1.0
            return True
"""


@pytest.fixture(scope="module")
def gain3(tmp_path_factory):
    from pythonfmu3.builder import FmuBuilder

    tmp = tmp_path_factory.mktemp("gain3")
    script = tmp / "gain3.py"
    script.write_text(textwrap.dedent(GAIN3))
    return FmuBuilder.build_FMU(script, dest=tmp)


@pytest.fixture(scope="module")
def stopper(tmp_path_factory):
    from .c_build import stopper_fmu

    return stopper_fmu(tmp_path_factory.mktemp("stopper"))


def _system(tmp_path, stopper, gain3, connection="stopper.echo -> gain.u"):
    (tmp_path / "sys.yaml").write_text(json.dumps({
        "components": {"stopper": {"fmu": str(stopper), "parameters": {"u": 0.5}},
                       "gain": {"fmu": str(gain3), "parameters": {"k": 3.0, "n": 2}}},
        "connections": [connection]}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 2.0,
                                                 "step": 0.1}))
    return tmp_path / "s.yaml"


def test_an_fmi3_fmu_runs_next_to_an_fmi2_fmu_and_agrees_with_fmpy(tmp_path, stopper, gain3):
    """FMI 2 Real -> FMI 3 Float64: stopper.echo = 2 (u = 0.5), gain.y = 3 * 2 + 2 + 1 = 9
    after its first step, as FMPy gives the FMI 3 FMU alone with that input."""
    from fmpy import read_model_description, simulate_fmu

    from cosim.run import simulate

    assert read_model_description(str(gain3)).fmiVersion == "3.0"
    mine = simulate(_system(tmp_path, stopper, gain3))
    assert (mine["stopper.echo"] == 2.0).all()
    theirs = simulate_fmu(str(gain3), stop_time=2.0, step_size=0.1, output_interval=0.1,
                          start_values={"u": 2.0, "k": 3.0, "n": 2}, output=["y"])
    np.testing.assert_array_equal(np.round(mine["time"] * 1e9), np.round(theirs["time"] * 1e9))
    np.testing.assert_allclose(mine["gain.y"], theirs["y"], rtol=0, atol=1e-12)
    assert mine["gain.y"][-1] == 9.0


def test_a_mistyped_connection_between_fmi2_and_fmi3_is_one_line_before_the_run(
        tmp_path, stopper, gain3, capsys):
    out = tmp_path / "out"
    path = _system(tmp_path, stopper, gain3, connection="stopper.echo -> gain.n")
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "type mismatch, Real -> Int32" in err
    assert "sys.yaml" in err and not out.exists()


def test_an_fmi3_integer_parameter_is_checked_against_its_type(tmp_path, stopper, gain3,
                                                                capsys):
    path = _system(tmp_path, stopper, gain3)
    assert main(["run", str(path), "--set", f"gain.n={2**31}", "--out",
                 str(tmp_path / "o")]) == 2
    assert "does not fit an FMI Int32" in capsys.readouterr().err


# --- our five components as FMI 3.0 FMUs ------------------------------------------------------
def _scenario(tmp_path, system: str, **extra) -> str:
    import yaml

    from .fmu_helpers import REPO

    doc = yaml.safe_load((REPO / "scenarios" / "default.yaml").read_text())
    doc.update(system=str(REPO / "scenarios" / "systems" / system), stop_time=90.0, **extra)
    path = tmp_path / f"{system}.json.yaml"
    path.write_text(json.dumps(doc))
    return str(path)


def test_our_five_fmi3_fmus_validate_and_can_save_their_state():
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from .fmu_helpers import ours3

    for name, fmu in ours3().items():
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and validate_fmu(str(fmu)) == [], name
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        types = {v.type for v in md.modelVariables}
        assert types <= {"Float64", "Int32", "Boolean", "String"} and "Float64" in types


@pytest.mark.parametrize("system", ["loop_fmi3.yaml", "loop_mixed.yaml"])
def test_the_fmi3_and_mixed_loops_equal_the_fmi2_loop(tmp_path, system):
    """The same wrappers through pythonfmu and pythonfmu3: every recorded value to 1e-12
    (in practice they are equal), the ODs' events and EI switches included."""
    from cosim.run import simulate

    from .fmu_helpers import ours, ours3

    ours(), ours3()
    fmi2 = simulate(_scenario(tmp_path, "loop.yaml"))
    other = simulate(_scenario(tmp_path, system))
    assert fmi2.keys() == other.keys()
    for name in fmi2:
        np.testing.assert_allclose(other[name], fmi2[name], rtol=0, atol=1e-12, err_msg=name)
    assert np.ptp(fmi2["carrier.x"]) > 0.5 and len(set(fmi2["ei.EI"])) > 1


def test_a_run_with_fmi3_components_resumes_to_identical_results(tmp_path):
    from cosim.run import resume_run, run_scenario

    from .fmu_helpers import ours, ours3

    ours(), ours3()
    path = _scenario(tmp_path, "loop_mixed.yaml")
    out = tmp_path / "o"
    assert run_scenario(path, out, progress=False, plot=False,
                        checkpoint_every=30.0)["status"] == "completed"
    whole = (out / "results.csv").read_bytes()
    assert json.loads((out / "checkpoint.json").read_text())["k_next"] == 600
    assert resume_run(out, progress=False)["status"] == "completed"  # from t = 60 s
    assert (out / "results.csv").read_bytes() == whole


def test_export_fmi_version_3_writes_fmi3_fmus_and_an_ssp_that_runs_like_the_fmi2_one(
        tmp_path, capsys):
    import zipfile

    from cosim.run import simulate

    from .fmu_helpers import REPO, ours3

    ours3()
    sc = str(REPO / "scenarios" / "default.yaml")
    assert main(["export", "--scenario", sc, "--out", str(tmp_path / "e2")]) == 0
    assert main(["export", "--scenario", sc, "--out", str(tmp_path / "e3"),
                 "--fmi-version", "3"]) == 0
    for fmu in (tmp_path / "e3").glob("*.fmu"):
        md = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
        assert 'fmiVersion="3.0"' in md, fmu.name
    fmi2 = simulate(tmp_path / "e2" / "lidar_esc.ssp", stop_time=60.0)
    fmi3 = simulate(tmp_path / "e3" / "lidar_esc.ssp", stop_time=60.0)
    for name in fmi2:
        np.testing.assert_allclose(fmi3[name], fmi2[name], rtol=0, atol=1e-12, err_msg=name)
    capsys.readouterr()
    assert main(["export", "--scenario", sc, "--out", str(tmp_path / "e4"), "--fmi-version",
                 "3", "--container"]) == 2
    assert "--container" in capsys.readouterr().err


@pytest.fixture(scope="module")
def stopper3(tmp_path_factory):
    from .c_build import stopper3_fmu

    return stopper3_fmu(tmp_path_factory.mktemp("stopper3"))


def test_a_c_fmi3_fmu_that_sets_terminate_simulation_ends_the_run_as_the_c_host_does(
        tmp_path, stopper, stopper3, gain3, capsys):
    """Three FMUs of two versions and two makers: the C FMI 2.0 Stopper feeds the C FMI 3.0
    Stopper3, which feeds the pythonfmu3 Gain3. Stopper3 sets terminateSimulation at 0.6 s:
    the run ends there as 'terminated', and Stopper3's columns equal the host's FMI 3.0 mode."""
    import csv
    import zipfile

    from .c_build import STOPPER3_TOKEN, host3

    (tmp_path / "sys.yaml").write_text(json.dumps({"components": {
        "stopper": {"fmu": str(stopper), "parameters": {"u": 0.5}},
        "s3": {"fmu": str(stopper3), "parameters": {"stop_at": 0.55}},
        "gain": {"fmu": str(gain3), "parameters": {"k": 3.0, "n": 0}}},
        "connections": ["stopper.echo -> s3.u", "s3.echo -> gain.u"]}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 2.0,
                                                 "step": 0.1}))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(out)]) == 0
    assert "component s3 asked to stop" in capsys.readouterr().out
    with (out / "results.csv").open() as fh:
        mine = list(csv.DictReader(fh))
    assert len(mine) == 7 and float(mine[-1]["time"]) == pytest.approx(0.6)
    assert float(mine[-1]["s3.echo"]) == 5.0 and float(mine[-1]["gain.y"]) == 16.0
    assert "s3 warning [logStatusWarning] stepped to t=0.6" in (out / "fmu.log").read_text()

    unzipped = tmp_path / "u"
    zipfile.ZipFile(stopper3).extractall(unzipped)
    subprocess.run([str(host3(tmp_path)), str(unzipped), "Stopper3", STOPPER3_TOKEN, "2.0",
                    "0.1", str(tmp_path / "c.csv"), "r:4=0.55", "r:2=2.0", "out:r:1:y",
                    "out:r:3:echo"], check=True, capture_output=True)
    with (tmp_path / "c.csv").open() as fh:
        theirs = list(csv.DictReader(fh))
    assert len(theirs) == len(mine)
    for a, b in zip(mine, theirs, strict=True):
        assert float(a["s3.y"]) == pytest.approx(float(b["y"]), abs=1e-12)
        assert float(a["s3.echo"]) == pytest.approx(float(b["echo"]), abs=1e-12)
