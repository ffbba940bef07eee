"""Foreign C FMUs driven by input files, at given tolerances, through the master and FMPy:
equal to the bit (issue 23). Stopper and SpeedControllerC take continuous Reals through
samples off the step grid, Integer and Boolean holds, a tunable parameter and a repeated
time stamp; Lag integrates at the tolerance it is given, so a tolerance lost on the way
changes its result. (The Reference FMUs and fmusim, which CI cannot build, were compared in
the issue's measurement; this is the part the suite can repeat in a few seconds.)"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.simulation import Input
from fmpy.util import read_csv

from cosim.errors import ConfigError
from cosim.inputs import InputSignals
from cosim.run import simulate
from cosim.system import load_system

from .c_build import lag_fmu, speed_controller_fmu, stopper_fmu

STEP = 0.125  # a binary fraction: FMPy's times k * h are then the master's counted times

STOPPER_IN = "time,u\n0,0\n0.35,1.2\n1.0,-0.4\n1.0,2.5\n1.7,0.3\n2.0,0.3\n"
LAG_IN = ("time,u,enable,k\n0,0,1,2\n0.3,1.5,1,2\n1.0,-0.5,1,2\n1.0,2.0,1,3\n2.0,2.0,0,3\n"
          "2.5,1.0,1,3\n4.0,0.5,1,3\n")


def _speed_controller_in() -> str:
    """R and heading through samples off the grid; mode 0 -> 1 -> 2 (Integer) and hold_lateral
    (Boolean) held, lateral_speed (tunable) changed, R jumping at a repeated stamp, t = 8."""
    rows = ["time,R,R_ref,v_protect,heading,mode,hold_lateral,lateral_speed"]
    for i in range(29):
        t = i * 0.5 + (0.13 if i % 4 == 1 else 0.0)
        late = t >= 8
        values = [2.0 + 0.8 * math.sin(0.4 * t), 2.5 + 0.1 * (t > 10), -0.3 * (t > 12),
                  0.2 * math.cos(0.3 * t), 0 if t < 5 else 1 if t < 12 else 2, int(not late),
                  0.15 * late]
        rows.append(",".join(map(repr, [t, *values])))
        if t == 8:
            rows.append(",".join(map(repr, [t, values[0] + 0.5, *values[1:]])))
    return "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("c_fmus")
    return {"stopper": stopper_fmu(tmp), "speed": speed_controller_fmu(tmp), "lag": lag_fmu(tmp)}


def _both(tmp: Path, fmu: Path, signals: str, stop: float, tolerance: float | None,
          start: dict | None = None) -> tuple[dict, dict, list[str]]:
    """The master's and FMPy's results for one FMU alone, fed the same file."""
    start = start or {}
    (tmp / "in.csv").write_text(signals)
    (tmp / "sys.yaml").write_text(f"components:\n  m: {{fmu: {fmu}}}\n")
    params = "".join(f"\n  m.{k}: {v}" for k, v in start.items())
    (tmp / "s.yaml").write_text(f"system: sys.yaml\nstop_time: {stop}\nstep: {STEP}\n"
                                + (f"parameters:{params}\n" if params else ""))
    ours = simulate(tmp / "s.yaml", input_file=tmp / "in.csv", relative_tolerance=tolerance)
    outputs = [v.name for v in read_model_description(str(fmu)).modelVariables
               if v.causality == "output"]
    theirs = simulate_fmu(str(fmu), stop_time=stop, output_interval=STEP,
                          input=read_csv(str(tmp / "in.csv")), relative_tolerance=tolerance,
                          start_values=start, output=outputs)
    return ours, theirs, outputs


@pytest.mark.parametrize(("name", "signals", "stop", "tolerance", "start"), [
    ("stopper", STOPPER_IN, 2.0, 1e-5, None),
    ("speed", _speed_controller_in(), 14.0, 1e-7, {"controller": "pid"}),
    ("speed", _speed_controller_in(), 14.0, None, None),
    ("lag", LAG_IN, 4.0, 1e-2, None),
    ("lag", LAG_IN, 4.0, None, None),  # both: the DefaultExperiment's 1e-3
], ids=["stopper", "speed-pid", "speed-deployed", "lag-1e-2", "lag-default"])
def test_c_fmus_fed_from_a_file_equal_fmpy_to_the_bit(tmp_path, fmus, name, signals, stop,
                                                       tolerance, start):
    ours, theirs, outputs = _both(tmp_path, fmus[name], signals, stop, tolerance, start)
    assert np.array_equal(ours["time"], theirs["time"])
    for v in outputs:
        assert np.array_equal(ours[f"m.{v}"], theirs[v].astype(float)), v
        assert len(set(ours[f"m.{v}"])) > 1, v  # the file drives it, not its start value


def test_the_tolerance_reaches_the_fmu_and_defaults_to_its_default_experiment(tmp_path,
                                                                              fmus):
    steps = {}
    for tolerance in (1e-2, 1e-3, 1e-6, None):
        ours, _, _ = _both(tmp_path, fmus["lag"], LAG_IN, 4.0, tolerance)
        steps[tolerance] = ours["m.steps"][-1]
    assert steps[1e-2] < steps[1e-3] < steps[1e-6]  # the FMU's own solver, finer each time
    assert steps[None] == steps[1e-3]  # the DefaultExperiment's, not the FMU's own 1e-6


FMI3_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Types" instantiationToken="{types}">
  <CoSimulation modelIdentifier="Types"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="f32" valueReference="1" causality="input" start="0"/>
    <Int64 name="i64" valueReference="2" causality="input" variability="discrete" start="0"/>
    <UInt64 name="u64" valueReference="3" causality="input" variability="discrete" start="0"/>
    <Int8 name="i8" valueReference="4" causality="input" variability="discrete" start="0"/>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"""


def _signals(tmp: Path, text: str) -> InputSignals:
    with zipfile.ZipFile(tmp / "Types.fmu", "w") as z:  # the description is all the file needs
        z.writestr("modelDescription.xml", FMI3_MD)
    (tmp / "sys.yaml").write_text("components:\n  m: {fmu: Types.fmu}\n")
    (tmp / "in.csv").write_text(text)
    return InputSignals(tmp / "in.csv", load_system(tmp / "sys.yaml"))


def test_input_columns_hold_what_their_fmi_types_hold(tmp_path):
    signals = _signals(tmp_path, "time,f32,i64,u64,i8\n0,0.9,-9223372036854775808,0,-128\n"
                                 "1,1.3,9223372036854775807,18446744073709551615,127\n")
    table = np.array([[0.9, 1.3]], dtype=np.float32)  # FMPy stores a Float32 column so
    for t in (0.25, 0.5, 0.8):
        fmpy_value = np.float32(Input.interpolate(t, np.array([0.0, 1.0]), table)[0][0])
        assert np.float32(signals.initial_values(t)[("m", "f32")]) == fmpy_value
    after: dict = {}
    signals.before_step(1.0, after.update)
    assert after[("m", "i64")] == 2**63 - 1 and after[("m", "u64")] == 2**64 - 1  # exact


def test_a_sample_outside_its_type_is_refused_in_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"in.csv: line 3, column 'i8': 300 does not fit an "
                                          r"FMI Int8 \(-128 to 127\)"):
        _signals(tmp_path, "time,f32,i64,u64,i8\n0,0,0,0,1\n1,0,0,0,300\n")
    with pytest.raises(ConfigError, match=r"line 2, column 'f32': 1e\+40 does not fit an FMI "
                                          "Float32"):
        _signals(tmp_path, "time,f32,i64,u64,i8\n0,1e40,0,0,1\n1,0,0,0,3\n")
