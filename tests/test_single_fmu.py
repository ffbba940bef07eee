"""One FMU on its own, as ``fmpy simulate Model.fmu`` runs it, and FMI 3.0.x (issue 34).

``lidar-esc run Model.fmu`` takes the FMU's DefaultExperiment (start, stop, step) as FMPy
chooses them, ``--set`` start values, ``--input-file`` inputs, ``--record`` outputs and
``--stop-time``, and writes a run folder; its results equal ``fmpy.simulate_fmu``'s on the
tests' C FMUs. A foreign FMI 3 FMU may say fmiVersion="3.0.1" (Dymola does) or any version
the FMI 3.0 schema allows."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from cosim.errors import ConfigError, SystemWarning
from cosim.fmufile import read_fmu
from cosim.run import simulate
from lidar_esc.cli import main

from .c_build import probe_fmu, stopper3_fmu, stopper_fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("single")
    return {"probe": probe_fmu(tmp), "stopper": stopper_fmu(tmp), "stopper3": stopper3_fmu(tmp),
            "dir": tmp}


def _edited(fmu: Path, dst: Path, old: str, new: str) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                assert old.encode() in data
                data = data.replace(old.encode(), new.encode(), 1)
            zout.writestr(item, data)
    return dst


def test_run_of_one_fmu_equals_fmpy_simulate_with_start_values_inputs_and_record(
        tmp_path, fmus):
    """With a step of 0.125 s (a binary fraction) FMPy's times k h are the master's counted
    times, so the two agree to the bit."""
    probe = _edited(fmus["probe"], tmp_path / "Probe.fmu", 'stepSize="0.1"', 'stepSize="0.125"')
    (tmp_path / "in.csv").write_text("time,u\n0,0\n0.35,1.2\n1.0,-0.4\n2.0,0.3\n")
    out = tmp_path / "run"
    assert main(["run", str(probe), "--set", "a=2", "--set", "Probe.b=0.5",
                 "--input-file", str(tmp_path / "in.csv"), "--record", "y", "z",
                 "--stop-time", "2", "--out", str(out)]) == 0
    ours = read_csv(str(out / "results.csv"))
    theirs = simulate_fmu(str(probe), stop_time=2.0, start_values={"a": 2, "b": 0.5},
                          input=read_csv(str(tmp_path / "in.csv")), output=["y", "z"])
    assert ours.dtype.names == ("time", "Probe.y", "Probe.z") and len(ours) == 17
    for name in ("time", "y", "z"):
        np.testing.assert_array_equal(ours[f"Probe.{name}" if name != "time" else name],
                                      theirs[name])
    assert (out / "summary.json").is_file() and (out / "run.json").is_file()


def test_without_a_default_experiment_the_run_takes_fmpys_own_choice(tmp_path, fmus):
    """No DefaultExperiment: FMPy runs 0 to 1 s in steps of auto_interval(1) = 2 ms."""
    bare = _edited(fmus["stopper"], tmp_path / "Bare.fmu",
                   '<DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>', "")
    ours = simulate(bare)
    theirs = simulate_fmu(str(bare))
    assert len(ours["time"]) == len(theirs) == 501
    # The Stopper's y is its own clock, t + h: FMPy's h_k = t_(k+1) - t_k and the master's
    # constant h differ in the last bit.
    np.testing.assert_allclose(ours["Stopper.y"], theirs["y"], rtol=2e-16, atol=0)


def test_info_and_check_of_one_fmu_use_its_default_experiment(fmus, capsys):
    assert main(["info", str(fmus["stopper"])]) == 0
    assert "one FMU, 0 to 10 s in steps of 0.1 s" in capsys.readouterr().out
    assert main(["check", str(fmus["stopper"]), "--set", "stop_at=3"]) == 0
    assert "100 steps of 0.1 s" in capsys.readouterr().out
    assert main(["check", str(fmus["stopper"]), "--set", "nope=3"]) == 2
    assert "has no variable 'nope'" in capsys.readouterr().err


@pytest.mark.parametrize("version, warns", [("3.0.1", False), ("3.0-rc.2", False),
                                            ("3.1", True), ("3.2.7-dev", True)])
def test_any_fmi_version_the_fmi3_schema_allows_runs(tmp_path, fmus, version, warns):
    fmu = _edited(fmus["stopper3"], tmp_path / "S3.fmu", 'fmiVersion="3.0"',
                  f'fmiVersion="{version}"')
    import warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        md = read_fmu(fmu, "t")
    said = [w for w in seen if issubclass(w.category, SystemWarning)]
    assert len(said) == warns and (not warns or f"FMI {version}; the master runs it as FMI "
                                   "3.0" in str(said[0].message))
    assert md.fmiVersion == version
    assert simulate(fmu, stop_time=1.0)["Stopper3.y"][-1] == pytest.approx(1.0)


def test_a_version_outside_the_schema_is_refused(tmp_path, fmus):
    fmu = _edited(fmus["stopper3"], tmp_path / "S4.fmu", 'fmiVersion="3.0"', 'fmiVersion="4.0"')
    with pytest.raises(ConfigError, match="FMI version: 4.0"):
        read_fmu(fmu, "t")


def test_a_run_that_is_not_a_whole_number_of_steps_ends_at_the_last_whole_step(tmp_path, fmus):
    """0 to 1 s in steps of 0.3 s: the master's steps are of one size, so it ends at 0.9 s,
    with one warning line (FMPy shortens a last step to 1 s for a variable-step FMU)."""
    odd = _edited(fmus["stopper"], tmp_path / "Odd.fmu",
                  'stopTime="10" stepSize="0.1"', 'stopTime="1" stepSize="0.3"')
    with pytest.warns(SystemWarning, match="the run ends at 0.9 s"):
        ours = simulate(odd)
    theirs = simulate_fmu(str(odd))
    assert list(ours["time"]) == pytest.approx([0.0, 0.3, 0.6, 0.9]) and theirs["time"][-1] == 1
    np.testing.assert_allclose(ours["Stopper.y"], theirs["y"][:4], rtol=1e-15)
