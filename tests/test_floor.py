"""The bench's FMI-call floor: trivial C twins of our five FMUs (``lidar_esc.floor``) are valid
FMI 2.0 FMUs with the same variables, and the default scenario runs on them unchanged."""

import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.run import simulate
from cosim.scenario import load_scenario
from lidar_esc.floor import floor_fmus
from tests.fmu_helpers import REPO

DEFAULT = REPO / "scenarios" / "default.yaml"


@pytest.fixture(scope="module")
def floors(tmp_path_factory):
    return floor_fmus(load_scenario(DEFAULT).system, tmp_path_factory.mktemp("floor"))


def _variables(fmu):
    md = read_model_description(str(fmu))
    return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit)
            for v in md.modelVariables]


def test_each_twin_is_a_valid_fmu_with_its_models_variables(floors):
    system = load_scenario(DEFAULT).system
    assert sorted(floors) == sorted(system.components)
    for name, fmu in floors.items():
        assert validate_fmu(str(fmu)) == [], name
        assert _variables(fmu) == _variables(system.components[name].fmu), name
        with zipfile.ZipFile(fmu) as z:  # C code only: no Python, no resources
            assert not any(n.endswith(".py") for n in z.namelist()), name


def test_the_default_scenario_runs_on_the_floor_with_every_output_moving(floors):
    swaps = {name: str(path) for name, path in floors.items()}
    out = simulate(DEFAULT, stop_time=1.0, swaps=swaps)
    t = out["time"]
    assert len(t) == 11
    # a twin's Real outputs are the time it stepped to: each step is made and read back
    np.testing.assert_allclose(out["sensor.R"][1:], t[1:])
    np.testing.assert_allclose(out["carrier.x"][1:], t[1:])


def test_python_fmus_are_called_holding_the_gil_and_c_fmus_releasing_it(floors):
    """A PythonFMU binary takes the GIL at every call, so it is called holding it (no two
    hand-overs a call); any other FMU's calls release it, so that a slow call never holds up
    this process's other threads. Both give the same results (the byte-identical checks)."""
    import ctypes

    from cosim.execution import Execution

    swaps = {"pid": str(floors["pid"])}
    execution = Execution(load_scenario(DEFAULT, swaps=swaps, stop_time=0.2))
    execution.initialize()
    try:
        def c_function(step):  # the C doStep its closure calls
            return step.__closure__[step.__code__.co_freevars.index("do_step")].cell_contents

        held = {name: bool(c_function(comp.step)._flags_ & ctypes._FUNCFLAG_PYTHONAPI)
                for name, comp in execution._comps.items()}
        assert held == {"sensor": True, "ei": True, "esc": True, "pid": False,
                        "carrier": True}
        assert {name: comp.holds_gil for name, comp in execution._comps.items()} == held
    finally:
        execution.close()
