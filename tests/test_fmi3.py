"""FMI 3.0 co-simulation FMUs in the master, next to FMI 2.0 ones: a foreign FMU built with
pythonfmu3 and the tests' hand-written C FMI 2.0 FMU in one system (a first part of issue 17;
our own five FMUs are still FMI 2.0 only)."""

import json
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
