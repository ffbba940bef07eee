"""Any box can be swapped: python: components give the FMU loop's results byte for byte, a
swap is one line of YAML or one --swap, slots are contracts, units are checked, and a user's
own ESC runs in-process and as an FMU with equal results."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.instances import InstancePool
from cosim.run import run_scenario, simulate
from cosim.scenario import load_scenario
from cosim.system import load_system
from fmus.build import build_fmu
from lidar_esc.cli import main

from .fmu_helpers import REPO, as_if_killed, ours

SYSTEMS = REPO / "scenarios" / "systems"
DEFAULT = REPO / "scenarios" / "default.yaml"
PYTHON = {"sensor": "fmus.lidar_esc_sensor:LidarSensor", "ei": "fmus.lidar_esc_ei:EIClassifier",
          "esc": "fmus.lidar_esc_esc:ModelGuidedESC", "pid": "fmus.lidar_esc_pid:SpeedController",
          "carrier": "fmus.lidar_esc_carrier:Carrier"}


@pytest.fixture(scope="module")
def pool():
    ours()
    with InstancePool() as p:
        yield p


def _run(tmp: Path, name: str, **kwargs) -> bytes:
    run_scenario(DEFAULT, tmp / name, progress=False, plot=False, **kwargs)
    return (tmp / name / "results.csv").read_bytes()


def test_the_all_python_loop_writes_the_fmu_loops_results_csv_byte_for_byte(tmp_path, pool):
    fmu = _run(tmp_path, "fmu", instances=pool)
    python = _run(tmp_path, "python", system=SYSTEMS / "loop_python.yaml", instances=pool)
    assert fmu == python and fmu.count(b"\n") == 2402  # the t0 row and 2400 steps


@pytest.mark.parametrize("name", sorted(PYTHON))
def test_each_component_in_process_next_to_four_fmus_changes_no_byte(tmp_path, pool, name):
    fmu = _run(tmp_path, "fmu", stop_time=30.0, instances=pool)
    mixed = _run(tmp_path, "mixed", stop_time=30.0, swaps={name: f"python:{PYTHON[name]}"},
                 instances=pool)
    assert fmu == mixed


def test_time_stamps_come_from_the_step_index(tmp_path, pool):
    rows = _run(tmp_path, "t", stop_time=60.0, instances=pool).decode().splitlines()
    times = [r.split(",", 1)[0] for r in rows[1:]]
    assert times[-1] == "60.0" and times[3] == "0.3"  # 0 + 600 * 0.1 would be 60.00000000000001
    assert all(len(t) <= 5 for t in times)


def _carrier_in(tmp: Path, unit: str, definition: str) -> Path:
    """Our Carrier, its x declared in ``unit`` (defined by ``definition``, a BaseUnit)."""
    src, dst = ours()["Carrier"], tmp / f"Carrier_{unit}.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode().replace("<UnitDefinitions>", f'<UnitDefinitions><Unit '
                                             f'name="{unit}">{definition}</Unit>', 1)
                head, _, tail = text.partition('name="x" ')
                text = head + 'name="x" ' + tail.replace('unit="m"', f'unit="{unit}"', 1)
                data = text.encode()
            zout.writestr(item, data)
    return dst


def test_units_of_one_dimension_convert_and_others_are_one_line_naming_both(tmp_path, capsys):
    """x in mm reaches the sensor's m through the factor (one note line) and fills the
    carrier slot's x in m (the contract notes the conversion); x in ks cannot: the slot's gap
    says so, and without contracts the connection is one line naming both ends, both units'
    SI exponents and factors."""
    for unit, definition in (("mm", '<BaseUnit m="1" factor="0.001"/>'),
                             ("ks", '<BaseUnit s="1" factor="1000"/>')):
        carrier = _carrier_in(tmp_path, unit, definition)
        (tmp_path / "sys.yaml").write_text(f"base: {SYSTEMS / 'loop.yaml'}\n"
                                           f"components:\n  carrier: {{fmu: {carrier}}}\n")
        code = main(["check-system", str(tmp_path / "sys.yaml")])
        out, err = capsys.readouterr()
        if unit == "mm":
            assert code == 0, err
            assert [line for line in err.splitlines() if "note:" in line] == [
                f"lidar-esc: note: {tmp_path / 'sys.yaml'}: connection 'carrier.x -> "
                "sensor.x': converts mm -> m: x 0.001"]
            assert "note: x is in mm, the slot's unit is m: its connections convert (mm -> m: " \
                "x 0.001)" in out
            continue
        assert code == 3
        assert "gap: x is in ks (s, factor 1000.0), the slot needs m (m, factor 1.0): another " \
            "quantity (Real in m: x position)" in out
        # Without contracts (with them the slot's gap comes first).
        (tmp_path / "free.yaml").write_text(f"base: {tmp_path / 'sys.yaml'}\ncontracts: null\n")
        assert main(["check-system", str(tmp_path / "free.yaml")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert "'carrier.x -> sensor.x'" in err[0] and "unit mismatch" in err[0]
        assert "carrier.x is in ks (s, factor 1000.0)" in err[0]
        assert "sensor.x in m (m, factor 1.0)" in err[0]


@pytest.mark.parametrize("unit, factor, high, gaps", [
    ("m", 1.0, 10.0, []), ("mm", 1e-3, 10000.0, []), ("mm", 1e-3, 10001.0, ["may range"]),
    ("km", 1e3, 0.01, []), ("km", 1e3, 10.0, ["may range"]),
], ids=["m", "mm-inside", "mm-beyond", "km-inside", "km-beyond"])
def test_a_slots_range_is_compared_in_the_slots_unit(tmp_path, unit, factor, high, gaps):
    """An output of range [0, high] in ``unit`` against the slot's [0, 10] m: the range
    converted into metres, then compared."""
    from types import SimpleNamespace

    from fmpy.model_description import BaseUnit, ModelVariable, Unit

    from cosim.contracts import check, load_contracts

    (tmp_path / "c.yaml").write_text("units: {m: {m: 1}}\nslots:\n  s:\n    variables:\n"
                                     "      R: {causality: output, type: Real, unit: m, min: 0, "
                                     "max: 10}\n")
    v = ModelVariable(name="R", type="Real", causality="output", variability="continuous",
                      unit=unit, min="0", max=repr(high))
    box = SimpleNamespace(name="b", label="B.fmu", model=SimpleNamespace(
        modelVariables=[v], unitDefinitions=[Unit(unit, BaseUnit(m=1, factor=factor))]))
    found, notes = check(box, load_contracts(tmp_path / "c.yaml")["s"])
    assert [g for g in found if any(w in g for w in gaps)] == found and len(found) == len(gaps)
    assert any("its connections convert" in n for n in notes) == (unit != "m")
def test_a_foreign_variable_without_a_unit_connects_with_one_warning(tmp_path):
    md_free = tmp_path / "NoUnits.fmu"
    with zipfile.ZipFile(ours()["Carrier"]) as zin, zipfile.ZipFile(md_free, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b' unit="m/s"', b"")
            zout.writestr(item, data)
    system = load_system(SYSTEMS / "loop.yaml", swaps={"carrier": str(md_free)})
    assert len(system.warnings) == 1 and "2 connection(s)" in system.warnings[0]
    assert "'pid.v_x -> carrier.v_x'" in system.warnings[0]


def test_check_system_lists_every_slot_and_every_gap(tmp_path, capsys):
    assert main(["check-system", str(SYSTEMS / "loop.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.count(": fulfilled") == 5 and "R [m, 0 to 10]" in out
    # The sensor in the carrier's slot: it has neither the carrier's inputs nor its outputs.
    # Every gap is listed at once, before any connection is looked at.
    swap = f"carrier={ours()['LidarSensor']}"
    assert main(["check-system", str(SYSTEMS / "loop.yaml"), "--swap", swap]) == 3
    out = capsys.readouterr().out
    assert "carrier (LidarSensor.fmu, FMI 2.0): slot carrier: 4 gaps" in out
    assert "gap: no input v_x (Real in m/s: body x velocity, + toward the target)" in out
    assert "gap: x is an input, the slot needs an output (Real in m: x position)" in out
    assert "absent: v_y (left unconnected), w_z (left unconnected)" in out
    # A run refuses it in one line that holds every gap.
    with pytest.raises(ConfigError, match="does not fulfil slot carrier, 4 gaps: no input v_x "
                       r"\(Real in m/s: .*\); x is an input, the slot needs an output \(Real in "
                       r"m: x position\); .*its inputs: x, y, heading; its outputs: R, I, beta"):
        load_system(SYSTEMS / "loop.yaml", swaps={"carrier": str(ours()["LidarSensor"])})


def test_a_derived_system_replaces_one_component_and_keeps_the_rest(tmp_path):
    (tmp_path / "d.yaml").write_text(f"base: {SYSTEMS / 'loop.yaml'}\ncomponents:\n"
                                     "  pid: {python: fmus.lidar_esc_pid:SpeedController}\n")
    base, derived = load_system(SYSTEMS / "loop.yaml"), load_system(tmp_path / "d.yaml")
    assert derived.connections == base.connections and derived.seeds == base.seeds
    assert derived.components["pid"].python and derived.components["ei"].fmu
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(ConfigError, match="leads back to .*a.yaml, a loop"):
        load_system(tmp_path / "a.yaml")


@pytest.mark.parametrize("ref, message", [
    ("os:system", "standard-library module"),
    ("fmus.lidar_esc_fmi:decode_state", "not a class derived from pythonfmu's Fmi2Slave"),
    ("no_such_package.mod:X", "no module 'no_such_package.mod' can be imported"),
    ("missing.py:X", "not found"),
    ("fmus.lidar_esc_pid", "must read 'package.module:Class'"),
])
def test_a_python_component_must_name_a_slave_class(tmp_path, ref, message):
    with pytest.raises(ConfigError, match=message):
        load_system(SYSTEMS / "loop.yaml", swaps={"pid": f"python:{ref}"})


def test_an_observer_stops_a_run_with_status_stopped(tmp_path, pool):
    from cosim.observers import Observer

    class UntilTen(Observer):
        def row(self, row):
            return row[0] < 10.0

    summary = run_scenario(DEFAULT, tmp_path / "o", progress=False, plot=False,
                           instances=pool, observers=[UntilTen()])
    assert summary["status"] == "stopped" and summary["failure"]["observer"] == "UntilTen"
    rows = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert rows[-1].startswith("10.0,") and len(rows) == 102
    assert main(["resume", str(tmp_path / "o")]) == 0  # a run that ended: nothing to resume


def test_simulate_honours_every_argument_for_a_loaded_scenario(pool):
    s = load_scenario(DEFAULT)
    r = simulate(s, stop_time=3.0, seed=5, sets=["sensor.od=0.6"],
                 start_values={"carrier.x0": 8.0}, instances=pool)
    assert r["time"][-1] == 3.0 and r["carrier.x"][0] == 8.0
    again = simulate(DEFAULT, stop_time=3.0, seed=5, sets=["sensor.od=0.6"],
                     start_values={"carrier.x0": 8.0}, instances=pool)
    assert all(np.array_equal(r[k], again[k]) for k in r)
    other = simulate(s, stop_time=3.0, seed=6, sets=["sensor.od=0.6"],
                     start_values={"carrier.x0": 8.0}, instances=pool)
    assert not np.array_equal(r["sensor.I"], other["sensor.I"])  # the seed reached the sensor
    with pytest.raises(ConfigError, match=r"stop_time=nan: must be a finite"):
        simulate(s, stop_time=float("nan"))
    with pytest.raises(ConfigError, match="whole number of steps"):
        simulate(s, stop_time=3.05)


def test_the_summary_is_strict_json_and_records_the_events_the_run_applied(tmp_path, pool):
    run_scenario(DEFAULT, tmp_path / "o", stop_time=70.0, progress=False, plot=False,
                 instances=pool)
    text = (tmp_path / "o" / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    assert summary["applied"] == [{"t": 60.0, "set": {"sensor.od": 0.6}}]


@pytest.fixture(scope="module")
def my_esc_fmu(tmp_path_factory) -> Path:
    return build_fmu(REPO / "examples" / "my_esc.py", tmp_path_factory.mktemp("examples"))


def test_a_users_own_esc_runs_in_process_and_as_an_fmu_with_equal_results(my_esc_fmu, pool):
    scenario = REPO / "examples" / "my_esc.yaml"
    assert len((REPO / "examples" / "my_esc.py").read_text().splitlines()) < 60
    python = simulate(scenario, stop_time=120.0, instances=pool)
    fmu = simulate(scenario, stop_time=120.0, swaps={"esc": str(my_esc_fmu)}, instances=pool)
    assert all(np.array_equal(python[k], fmu[k]) for k in python)
    # It regulates: at OD 0 it ends within 10 % of the true optimum the metrics find (4.5 m).
    at_od0 = (python["time"] > 48) & (python["time"] <= 60)
    assert abs(python["sensor.R"][at_od0].mean() - 4.5) < 0.45


def test_a_differential_drive_carrier_fulfils_the_carrier_slot_and_regulates(tmp_path, pool):
    system = load_system(SYSTEMS / "loop.yaml",
                         swaps={"carrier": "python:fmus.lidar_esc_diffdrive:DiffDriveCarrier"})
    assert system.components["carrier"].python
    omni = simulate(DEFAULT, stop_time=60.0, instances=pool)
    diff = simulate(DEFAULT, stop_time=60.0, instances=pool,
                    swaps={"carrier": "python:fmus.lidar_esc_diffdrive:DiffDriveCarrier"})
    # Along a line with the heading held, both plants are the same first-order lag per wheel.
    assert abs(diff["sensor.R"][-100:].mean() - omni["sensor.R"][-100:].mean()) < 0.01


def test_an_in_process_run_resumes_from_its_checkpoint_to_identical_results(tmp_path, pool):
    full = tmp_path / "full"
    run_scenario(DEFAULT, full, stop_time=20.0, progress=False, plot=False, instances=pool,
                 system=SYSTEMS / "loop_python.yaml")
    cut = tmp_path / "cut"
    run_scenario(DEFAULT, cut, stop_time=20.0, progress=False, plot=False, instances=pool,
                 system=SYSTEMS / "loop_python.yaml", checkpoint_every=10.0)
    rows = (cut / "results.csv").read_bytes().splitlines(keepends=True)
    (cut / "results.csv").write_bytes(b"".join(rows[:150]))  # killed at t = 14.8 s
    assert main(["resume", str(as_if_killed(cut))]) == 0
    assert (cut / "results.csv").read_bytes() == (full / "results.csv").read_bytes()
