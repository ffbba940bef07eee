"""What our FMUs tell a vendor's tool (issue 34), in the FMI 2.0 and 3.0 builds alike: a
DefaultExperiment, no direct feedthrough, the carrier's pose calculated from its initial
pose, one honest step-size claim, a description and a version, degrees to display."""

from __future__ import annotations

import math
import shutil
import zipfile

import pytest
from fmpy import read_model_description

from .fmu_helpers import ours, ours3

SCAN_CLOCKED = {"LidarSensor", "EIClassifier", "ModelGuidedESC"}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def built(request) -> dict:
    fmus = ours() if request.param == 2 else ours3()
    return {name: read_model_description(str(path), validate=True)
            for name, path in fmus.items()}


def test_every_fmu_says_its_experiment_step_claim_version_and_description(built):
    for name, md in built.items():
        exp = md.defaultExperiment
        assert (float(exp.startTime), float(exp.stepSize)) == (0.0, 0.1), name
        assert md.coSimulation.canHandleVariableCommunicationStepSize == (
            name not in SCAN_CLOCKED), name
        assert md.version.startswith("0.") and "+" in md.version, name  # lidar-esc + tag
        assert md.description and "numpy" in md.description, name


def test_every_output_changes_only_in_do_step(built):
    for name, md in built.items():
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert [u.variable for u in md.outputs] == outputs, name
        assert all(u.dependencies == [] for u in md.outputs), name


def test_the_carriers_pose_is_calculated_from_its_initial_pose(built):
    md = built["Carrier"]
    pose = {v.name: v for v in md.modelVariables if v.name in ("x", "y", "heading")}
    assert all(v.initial == "calculated" and v.start is None for v in pose.values())
    unknowns = {u.variable.name: [d.name for d in u.dependencies] for u in md.initialUnknowns}
    assert unknowns == {"x": ["x0"], "y": ["y0"], "heading": ["heading0"]}


def test_angles_display_in_degrees(built):
    for md in built.values():
        for v in md.modelVariables:
            if getattr(v, "unit", None) in ("rad", "rad/s"):
                assert v.displayUnit == {"rad": "deg", "rad/s": "deg/s"}[v.unit], v.name
        for unit in md.unitDefinitions:
            if unit.name in ("rad", "rad/s"):
                assert unit.displayUnits[0].factor == pytest.approx(180 / math.pi, rel=1e-15)


@pytest.mark.parametrize("fmi", [2, 3])
def test_in_initialization_mode_the_carrier_reads_its_initial_pose(tmp_path, fmi):
    """FMPy's slave, as a host that reads InitialUnknowns before exitInitializationMode."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    fmu = (ours() if fmi == 2 else ours3())["Carrier"]
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    zipfile.ZipFile(fmu).extractall(tmp_path)
    slave = (FMU2Slave if fmi == 2 else FMU3Slave)(
        guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier="Carrier",
        instanceName="c")
    try:
        slave.instantiate()
        if fmi == 2:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        else:
            slave.enterInitializationMode(startTime=0.0)
        set_, get = (slave.setReal, slave.getReal) if fmi == 2 else (slave.setFloat64,
                                                                       slave.getFloat64)
        set_([refs["x0"], refs["heading0"]], [3.5, 0.25])
        assert get([refs["x"], refs["y"], refs["heading"]]) == [3.5, 0.0, 0.25]
        slave.exitInitializationMode()
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(tmp_path, ignore_errors=True)


def test_a_scan_clocked_fmu_refuses_another_step_in_process():
    from fmus.lidar_esc_sensor import LidarSensor

    sensor = LidarSensor(instance_name="s", resources=None)
    sensor.exit_initialization_mode()
    assert sensor.do_step(0.0, 0.1)
    with pytest.raises(ValueError, match="must be 0.1 s, not 0.05"):
        sensor.do_step(0.1, 0.05)
