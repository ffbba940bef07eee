"""Export to third-party tools: SSP, libcosim agreement, FMPy's SSP runner, a container FMU."""

import csv
import os
import zipfile

import fmpy
import numpy as np
import pytest
from lxml import etree

from cosim.libcosim_run import run_ssp_in_libcosim
from cosim.run import run_scenario
from lidar_esc.export import export

from .fmu_helpers import REPO
from .test_live import Page, run_live

SCHEMAS = os.path.join(os.path.dirname(fmpy.__file__))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    export(REPO / "scenarios" / "default.yaml", out, container=True)
    return out


def ours(ssp, tmp, stop, algorithm):
    run_scenario(ssp, tmp, stop_time=stop, algorithm=algorithm, progress=False)
    with open(tmp / "results.csv") as fh:
        rows = list(csv.reader(fh))
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}


def test_export_writes_fmus_ssp_and_readme(exported):
    names = {p.name for p in exported.iterdir()}
    assert {"LidarSensor.fmu", "EIClassifier.fmu", "ModelGuidedESC.fmu", "SpeedController.fmu",
            "Carrier.fmu", "lidar_esc.ssp", "README.md", "lidar_esc_loop.fmu"} <= names
    readme = (exported / "README.md").read_text()
    assert "from_ssp_file" in readme and "simulate_ssp" in readme and "LD_PRELOAD" in readme


def test_the_readme_says_once_what_a_host_needs_and_why_the_fmus_guard_their_exit(exported):
    readme = (exported / "README.md").read_text()
    with zipfile.ZipFile(exported / "LidarSensor.fmu") as z:
        requirement = z.read("resources/requirements.txt").decode().strip()
    assert readme.count(requirement) == 1 and "scipy" not in readme  # numpy only, said once
    assert readme.count("## What a host needs") == 1 and "libpython" in readme
    assert "finalizePythonInterpreter" in readme and "SIGABRT" in readme


def test_ssp_and_fmus_validate_against_the_schemas_fmpy_ships(exported):
    with zipfile.ZipFile(exported / "lidar_esc.ssp") as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
        ssv = etree.fromstring(z.read("resources/fmpy_parameters.ssv"))
    schema = etree.XMLSchema(etree.parse(
        os.path.join(SCHEMAS, "ssp", "schema", "SystemStructureDescription.xsd")))
    assert schema.validate(ssd), schema.error_log
    ssv_schema = etree.XMLSchema(etree.parse(
        os.path.join(SCHEMAS, "ssp", "schema", "SystemStructureParameterValues.xsd")))
    assert ssv_schema.validate(ssv), ssv_schema.error_log
    assert len(fmus) == 5
    fmi = etree.XMLSchema(etree.parse(os.path.join(SCHEMAS, "schema", "fmi2",
                                                   "fmi2ModelDescription.xsd")))
    for fmu in (*exported.glob("*.fmu"),):
        md = etree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
        assert fmi.validate(md), (fmu.name, fmi.error_log)


def test_libcosim_runs_the_ssp_and_agrees_with_our_jacobi_master(exported, tmp_path):
    """libcosim's fixed-step algorithm hands values over at the macro step, like Jacobi."""
    variables = [("sensor", "R"), ("esc", "R_ref"), ("carrier", "x")]
    theirs = run_ssp_in_libcosim(exported / "lidar_esc.ssp", 120.0, 0.1, variables)
    mine = ours(exported / "lidar_esc.ssp", tmp_path, 120.0, "jacobi")
    # The same communication points, t0 included, compared exactly (in integer nanoseconds).
    assert np.array_equal(np.round(theirs["time"] * 1e9), np.round(mine["time"] * 1e9))
    assert len(theirs["time"]) == 1201
    for comp, var in variables:
        ref = f"{comp}.{var}"
        np.testing.assert_allclose(theirs[ref], mine[ref], rtol=0, atol=1e-9, err_msg=ref)
    assert np.ptp(mine["carrier.x"]) > 1.0  # the loop really moved the carrier


def test_fmpys_ssp_runner_runs_the_exported_ssp(exported):
    """FMPy ignores ssd:ParameterBindings; our extra SSV parameter set carries the values."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    ssp = str(exported / "lidar_esc.ssp")
    bare = simulate_ssp(ssp, stop_time=20.0, step_size=0.1)
    assert bare["carrier.x"][0] == pytest.approx(7.0)  # the FMU's default, not the binding
    values = read_ssv(ssp, "resources/fmpy_parameters.ssv")
    r = simulate_ssp(ssp, stop_time=20.0, step_size=0.1, parameter_set=values)
    assert r["carrier.x"][0] == pytest.approx(7.5)  # the scenario's carrier.x0
    assert r["time"][-1] == pytest.approx(20.0, abs=0.11)
    assert 0.5 < r["sensor.R"][-1] < 4.9 and r["carrier.x"][-1] != r["carrier.x"][0]


def test_container_fmu_validates_and_equals_the_loop_from_t0(exported, tmp_path):
    """FMPy's container steps its FMUs side by side, as our Jacobi does: every row equal, the
    t0 row and the first step included (the carrier's pose is calculated from x0 at
    initialization, so the sensor scans from 7.5 m, not the pose's old start of 7 m)."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    container = exported / "lidar_esc_loop.fmu"
    assert validate_fmu(str(container)) == []
    # Only what FMI 2.0 (2.3) lays out, and only the platforms every inner FMU has.
    names = zipfile.ZipFile(container).namelist()
    assert {n.split("/")[0] for n in names} == {"modelDescription.xml", "binaries", "resources"}
    inner = [{n.split("/")[1] for n in zipfile.ZipFile(f).namelist()
              if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]}
             for f in exported.glob("*.fmu") if f != container]
    platforms = {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                 and n.split("/")[2]}
    assert inner and platforms == set.intersection(*inner)
    outputs = ["sensor.R", "esc.R_ref", "esc.J", "ei.EI", "carrier.x"]
    r = simulate_fmu(str(container), stop_time=60.0, step_size=0.1, output_interval=0.1,
                     output=outputs)
    five = ours(exported / "lidar_esc.ssp", tmp_path, 60.0, "jacobi")
    assert r["sensor.R"][1] == five["sensor.R"][1] == 2.512
    for name in outputs:
        np.testing.assert_array_equal(r[name], five[name], err_msg=name)


def test_the_container_says_what_it_needs_and_what_its_variables_are(exported, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    container = exported / "lidar_esc_loop.fmu"
    md = read_model_description(str(container), validate=True)
    assert md.coSimulation.needsExecutionTool
    v = {x.name: x for x in md.modelVariables}
    assert (v["carrier.x0"].unit, v["sensor.R"].unit) == ("m", "m")
    assert v["sensor.R"].description == "sensor: mean range of valid returns (0: none)"
    assert {u.name for u in md.unitDefinitions} >= {"m", "1"}
    assert v["carrier.x"].initial == "calculated"
    assert [(u.variable.name, [d.name for d in u.dependencies]) for u in md.initialUnknowns] \
        == [("carrier.x", ["carrier.x0"]), ("carrier.y", [])]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(container), str(tmp_path / "c")),
                      modelIdentifier="container_fmu", instanceName="c")
    slave.instantiate()
    try:
        slave.setDebugLogging(True, [])  # FMPy raises on any status but fmi2OK/fmi2Warning
    finally:
        slave.freeInstance()


ALONE = {
    "LidarSensor": ("sensor", {"x": 7.2, "od": 1.5, "seed": 3}),
    "EIClassifier": ("ei", {"R": 2.0, "I": 420.0, "beta": 1680.0, "PN": 20.0, "FOV": 0.7,
                            "valid": True}),
    "ModelGuidedESC": ("esc", {"R": 2.1, "I": 410.0, "PN": 19.0, "FOV": 0.66, "valid": True,
                               "EI": 3, "method": "improved"}),
    "SpeedController": ("pid", {"R": 2.5, "R_ref": 2.0, "mode": 1, "controller": "pid"}),
    "Carrier": ("carrier", {"v_x": 0.4, "w_z": 0.2, "x0": 3.0}),
}


@pytest.mark.parametrize("model", list(ALONE))
def test_each_fmu_alone_in_libcosim_matches_our_master(model, tmp_path):
    import json

    from cosim.libcosim_run import run_fmu_in_libcosim

    from .fmu_helpers import ours as built

    fmu = built()[model]
    name, values = ALONE[model]
    theirs = run_fmu_in_libcosim(fmu, name, values, 5.0, 0.1)
    (tmp_path / "sys.yaml").write_text(json.dumps(
        {"components": {name: {"fmu": str(fmu), "parameters": values}}}))
    (tmp_path / "s.yaml").write_text(json.dumps({"system": "sys.yaml", "stop_time": 5.0,
                                                 "step": 0.1}))
    mine = ours(tmp_path / "s.yaml", tmp_path / "out", 5.0, "gauss-seidel")
    assert np.array_equal(np.round(theirs.pop("time") * 1e9), np.round(mine["time"] * 1e9))
    assert theirs
    for ref, series in theirs.items():
        np.testing.assert_allclose(series, mine[ref], rtol=0, atol=1e-12, err_msg=ref)


def test_a_live_session_of_the_ssp_uses_the_generic_page_and_replays_byte_identically(
        exported, tmp_path):
    seen = {}

    async def drive(page: Page) -> None:
        seen.update(page.hello)
        reply = await page.set("sensor.od", 0.8)
        await page.until(lambda p: p.note("applied", reply["id"]))
        await page.send(cmd="pace", pace="max")
        await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))

    summary = run_live(tmp_path, drive, exported / "lidar_esc.ssp", stop_time=6.0, pace="x10")
    assert summary["status"] == "completed" and not seen["has_scene"]  # no plug-in for an SSP
    assert [a["set"] for a in summary["applied"]] == [{"sensor.od": 0.8}]
    replay = run_scenario(tmp_path / "live" / "session.yaml", tmp_path / "replay",
                          progress=False, plot=False)
    assert replay["status"] == "completed"
    assert (tmp_path / "live" / "results.csv").read_bytes() == \
        (tmp_path / "replay" / "results.csv").read_bytes()


def test_the_container_binaries_answer_set_debug_logging_and_nothing_else_changes():
    """Both of FMPy's container binaries a container keeps (linux64 ELF, win64 PE): three
    bytes at fmi2SetDebugLogging, the rest as shipped."""
    from pathlib import Path

    from lidar_esc.container_binary import (
        RETURN_OK,
        SYMBOL,
        _elf_offset,
        _pe_offset,
        answer_debug_logging,
    )

    binaries = Path(fmpy.__file__).parent / "container_fmu" / "binaries"
    for name, find in (("x86_64-linux/container_fmu.so", _elf_offset),
                       ("x86_64-windows/container_fmu.dll", _pe_offset)):
        data = (binaries / name).read_bytes()
        at = find(data, SYMBOL)
        patched = answer_debug_logging(data)
        assert at is not None and patched[at:at + 3] == RETURN_OK and data[at:at + 3] != RETURN_OK
        assert patched[:at] == data[:at] and patched[at + 3:] == data[at + 3:], name
    assert answer_debug_logging(b"not a binary") == b"not a binary"


def test_a_container_of_a_system_whose_connection_converts_is_refused(tmp_path):
    from cosim.errors import ConfigError

    (tmp_path / "sys.yaml").write_text(
        f"base: {REPO / 'scenarios' / 'systems' / 'loop.yaml'}\nconnections:\n"
        "  - 'pid.v_x -> carrier.v_x': {factor: 0.5}\n")
    (tmp_path / "s.yaml").write_text("system: sys.yaml\nstop_time: 1.0\nstep: 0.1\n")
    with pytest.raises(ConfigError, match="converts or transforms its value"):
        export(tmp_path / "s.yaml", tmp_path / "out", container=True)
