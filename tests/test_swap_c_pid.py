"""The `pid` slot swapped for a foreign FMU: SpeedControllerC, the speed controller written in C
as an FMI 2.0 co-simulation FMU (tests/c/speed_controller_fmu2.c, built by tests/c_build.py).

The swap changes one line of the system file. The loop with it must equal the loop with our
Python SpeedController FMU to 1e-9 in every column; each short run is checked to contain what
it is meant to exercise (protection, its release, lateral motion, controller changes)."""

from __future__ import annotations

import ctypes
import json
import math
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from fmpy import fmi2 as fmpy2
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim.instances import InstancePool
from cosim.run import SimulationFailedError, resume_run, run_scenario, simulate
from cosim.scenario import load_scenario
from lidar_esc.cli import main
from models.speed_controller import CONTROLLERS, CarrierCommand
from models.supervisor import Mode

from .c_build import host, speed_controller_fmu
from .fmu_helpers import REPO, ours

LOOP = REPO / "scenarios" / "systems" / "loop.yaml"
TOLERANCE = 1e-9  # issue 22: the loop equals the Python PID's to 1e-9


@pytest.fixture(scope="module")
def c_pid(tmp_path_factory) -> Path:
    return speed_controller_fmu(tmp_path_factory.mktemp("c_pid"))


@pytest.fixture(scope="module")
def systems(c_pid, tmp_path_factory) -> dict[str, Path]:
    """loop.yaml, and loop.yaml with the C FMU as pid: the one line that differs."""
    ours()
    folder = tmp_path_factory.mktemp("systems")
    paths = {"python": LOOP, "c": folder / "loop_c.yaml"}
    paths["c"].write_text(f"base: {LOOP}\ncomponents:\n  pid: {{fmu: {c_pid}}}\n")
    return paths


@pytest.fixture(scope="module")
def pool():
    """One instance of each FMU for the module's runs, fmi2Reset between them (the C FMU's
    reset is then part of every comparison after the first)."""
    with InstancePool() as instances:
        yield instances


def scenario_file(system: Path, name: str, tmp: Path, events=(), **changes) -> Path:
    """scenarios/NAME on ``system``, with top-level ``changes`` and extra ``events``."""
    doc = yaml.safe_load((REPO / "scenarios" / name).read_text())
    doc.update(system=str(system), **changes)
    doc["events"] = [*(doc.get("events") or []), *events]
    path = tmp / f"{system.stem}_{Path(name).stem}.yaml"
    path.write_text(json.dumps(doc))
    return path


def scenario_on(system: Path, name: str, tmp: Path, sets=(), events=(), **changes):
    return load_scenario(scenario_file(system, name, tmp, events, **changes), sets=list(sets))


def both(systems, pool, name: str, tmp: Path, **kwargs) -> tuple[dict, dict, float]:
    """The two loops' results and the largest difference over every column."""
    runs = {}
    for which, system in systems.items():
        s = scenario_on(system, name, tmp, **kwargs)
        assert s.system.components["pid"].fmu.name == (
            "SpeedControllerC.fmu" if which == "c" else "SpeedController.fmu")
        runs[which] = simulate(s, instances=pool)
    py, c = runs["python"], runs["c"]
    assert list(py) == list(c) and len(py["time"]) == len(c["time"])
    for column in ("pid.v_x", "pid.v_y", "pid.w_z"):
        assert np.isfinite(c[column]).all()
    worst = max(float(np.max(np.abs(py[k] - c[k]))) for k in py)
    print(f"{name} {kwargs}: max |python - C| over {len(py)} columns = {worst:.3g}")
    return py, c, worst


def test_the_default_scenario_with_the_c_pid_equals_the_python_pid(systems, pool, tmp_path):
    py, c, worst = both(systems, pool, "default.yaml", tmp_path)
    assert worst <= TOLERANCE
    # The run exercises the deployed law in both schedules, and the carrier moves.
    assert set(np.unique(c["esc.mode"])) >= {Mode.LOOKUP, Mode.ESC}
    assert np.ptp(c["carrier.x"]) > 0.5 and np.abs(c["pid.v_x"]).max() > 0.1


def _episodes(mode: np.ndarray) -> tuple[int, int]:
    """(protection episodes entered, episodes released)."""
    protect = mode == Mode.PROTECT
    return int(np.sum(protect[1:] & ~protect[:-1])), int(np.sum(~protect[1:] & protect[:-1]))


@pytest.mark.parametrize("name, sets, stop", [
    # The robot's ESC-only law keeps its error history through protection.
    ("experiment1/esc-only_wooden_door_od0.yaml", [], 16.0),
    # The designed PID restarts after protection, and saturates at 1.2 m/s.
    ("experiment1/esc-only_wooden_door_od0.yaml", ["pid.controller=pid"], 16.0),
    # The deployed law restarts after protection.
    ("experiment1/no-lookup_wooden_door_od0.yaml", [], 30.0),
])
def test_runs_through_protection_equal_the_python_pid(systems, pool, tmp_path, name, sets,
                                                     stop):
    py, c, worst = both(systems, pool, name, tmp_path, sets=sets, stop_time=stop)
    assert worst <= TOLERANCE
    entered, released = _episodes(c["esc.mode"])
    assert entered >= 2 and released >= 1  # the law runs after protection, then meets it again
    if sets:
        assert np.abs(c["pid.v_x"]).max() == pytest.approx(1.2)  # the PID saturated


def test_lateral_motion_and_controller_changes_mid_run_equal_the_python_pid(systems, pool,
                                                                           tmp_path):
    """Experiment II's corridor (hold_lateral switches v_y), with the tunable parameters
    changed by events: each controller change starts the new law afresh."""
    changes = [{"t": 8, "set": {"pid.controller": "pid"}},
               {"t": 13, "set": {"pid.controller": "thesis-esc-only", "pid.lateral_speed": 0.3}},
               {"t": 18, "set": {"pid.controller": "thesis-deployed"}}]
    # At OD 0.6 the carrier starts along the corridor within a second (at OD 0, after 12 s).
    py, c, worst = both(systems, pool, "experiment2/model-guided_corridor.yaml", tmp_path,
                        events=changes, stop_time=24.0, sets=["sensor.od=0.6"])
    assert worst <= TOLERANCE
    v_y = c["pid.v_y"]
    assert set(np.round(np.unique(v_y), 9)) >= {0.0, 0.15, 0.3}  # held, moving, retuned


@pytest.mark.parametrize("controller, every", [("thesis-esc-only", 4.0), ("pid", 6.5)])
def test_a_run_resumed_from_a_checkpoint_through_the_c_pid_equals_one_uninterrupted(
        systems, tmp_path, controller, every):
    """The last checkpoint falls just after a protection episode ends (11.7 s, and 12.9 s for
    the PID); the resumed run meets protection again with the C FMU's restored state."""
    path = scenario_file(systems["c"], "experiment1/esc-only_wooden_door_od0.yaml", tmp_path,
                         stop_time=16.0, metrics=None)  # the rows are the point here
    out = tmp_path / "out"
    assert run_scenario(path, out, sets=[f"pid.controller={controller}"], progress=False,
                        plot=False, checkpoint_every=every)["status"] == "completed"
    whole = (out / "results.csv").read_bytes()
    doc = json.loads((out / "checkpoint.json").read_text())
    k = doc["k_next"]
    assert doc["t_next"] == pytest.approx(max(j * every for j in range(1, 9) if j * every < 16))
    (out / "summary.json").write_text('{"status": "running"}\n')  # as a kill leaves it
    assert resume_run(out, progress=False)["status"] == "completed"
    assert (out / "results.csv").read_bytes() == whole
    rows = [line.split(",") for line in whole.decode().splitlines()]
    mode = np.array([float(r[rows[0].index("esc.mode")]) for r in rows[1:]])
    assert mode[k] != Mode.PROTECT and _episodes(mode[k:])[0] >= 1


# --- the FMU alone -------------------------------------------------------------------------
def test_the_c_fmu_passes_fmpy_validate_and_declares_the_python_fmus_interface(c_pid):
    """Same names, value references, types, causalities, variabilities and start values as our
    SpeedController; and what pythonfmu cannot write: units, ranges, descriptions."""
    assert validate_fmu(str(c_pid)) == []  # what `fmpy validate` runs
    mine = read_model_description(str(c_pid), validate=True)
    theirs = read_model_description(str(ours()["SpeedController"]))
    key = lambda v: (v.name, v.valueReference, v.type, v.causality, v.variability,  # noqa: E731
                     str(v.start).lower())
    assert [key(v) for v in mine.modelVariables] == [key(v) for v in theirs.modelVariables]
    units = {u.name for u in mine.unitDefinitions}
    assert units == {"m", "m/s", "rad", "rad/s"}
    for v in mine.modelVariables:
        assert v.description, v.name
        assert (v.unit in units) if v.type == "Real" else v.unit is None
    assert {v.name: v.unit for v in mine.modelVariables if v.type == "Real"} == {
        "R": "m", "R_ref": "m", "v_protect": "m/s", "heading": "rad", "lateral_speed": "m/s",
        "v_x": "m/s", "v_y": "m/s", "w_z": "rad/s"}
    cs = mine.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert [(o.variable.name, o.dependencies) for o in mine.outputs] == [
        ("v_x", []), ("v_y", []), ("w_z", [])]  # no direct feedthrough: doStep sets them


class Instance:
    """The C FMU driven through FMPy's FMU2Slave, its log messages kept."""

    def __init__(self, fmu: Path, tmp: Path) -> None:
        from fmpy.logging import addLoggerProxy

        self.md = read_model_description(str(fmu))
        unzipped = tmp / "unzipped"
        zipfile.ZipFile(fmu).extractall(unzipped)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = fmpy2.FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzipped),
                                   modelIdentifier=self.md.coSimulation.modelIdentifier,
                                   instanceName="cpid")
        self.messages: list[tuple[int, str, str]] = []
        self._logger = fmpy2.fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, text: self.messages.append(
                (status, category.decode(), text.decode())))
        self.callbacks = fmpy2.fmi2CallbackFunctions(logger=self._logger)
        addLoggerProxy(ctypes.byref(self.callbacks))  # formats the message, as hosts do
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)

    def start(self, **values) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()

    def set(self, **values) -> None:
        for name, value in values.items():
            setter = {str: self.fmu.setString, bool: self.fmu.setBoolean,
                      int: self.fmu.setInteger, float: self.fmu.setReal}[type(value)]
            setter([self.vr[name]], [value])

    def outputs(self) -> tuple[float, float, float]:
        return tuple(self.fmu.getReal([self.vr[n] for n in ("v_x", "v_y", "w_z")]))


@pytest.fixture
def inst(c_pid, tmp_path):
    instance = Instance(c_pid, tmp_path)
    yield instance
    instance.fmu.freeInstance()


def _inputs(seed: int, n: int) -> list[dict]:
    """Steps of random inputs: mode and hold_lateral in spells, protection speeds, ranges on a
    0.01 m grid (exact ties), jumps far outside the schedules, step sizes that are not 0.1."""
    rng = np.random.default_rng(seed)
    mode, hold, steps = 0, True, []
    for k in range(n):
        if rng.random() < 0.05:
            mode = int(rng.integers(0, 3))
        if rng.random() < 0.05:
            hold = not hold
        far = rng.random() < 0.1
        step = {"R": round(float(rng.uniform(0.0, 30.0 if far else 6.0)), 2),
                "R_ref": round(float(rng.uniform(0.5, 5.0)), 2),
                "v_protect": float(rng.choice([0.2, -0.3, 0.0])),
                "heading": float(rng.normal(0.0, 0.5)), "mode": mode, "hold_lateral": hold,
                "h": float(rng.choice([0.1, 0.1, 0.1, 0.05, 0.25, 0.3, 0.7]))}
        if k % 250 == 100:
            step["controller"] = CONTROLLERS[(k // 250) % len(CONTROLLERS)]
        if k % 400 == 200:
            step["lateral_speed"] = round(float(rng.uniform(-0.3, 0.3)), 3)
        steps.append(step)
    return steps


def _at_the_bounds() -> list[dict]:
    """A fresh deployed law's first tick (e_prev = 0) with u exactly a tier's bound, of each
    sign, in each schedule: e = 2 b gives u = 0.15 e + 0.15 e + 0.2 e = b, exactly."""
    import models.speed_controller as sc

    steps, base = [], {"v_protect": 0.0, "heading": 0.0, "hold_lateral": True, "h": 0.1}
    for controller, mode, schedule in (("thesis-deployed", 1, sc._ESC_SCHEDULE),
                                       ("thesis-deployed", 0, sc._LOOKUP_SCHEDULE),
                                       ("thesis-esc-only", 1, sc._ESC_ONLY_SCHEDULE)):
        for bound in (b for b, _ in schedule if math.isfinite(b)):
            e = 2 * bound
            assert 0.15 * e + 0.15 * (e + 0.0) + 0.2 * (e - 0.0) == bound
            for R, R_ref in ((e, 0.0), (e, 2 * e)):  # e and -e, exactly, with a return
                steps.append({**base, "controller": "pid", "R": 0.0, "R_ref": 0.0, "mode": 1})
                steps += [{**base, "controller": controller, "R": R, "R_ref": R_ref,
                           "mode": mode}] * 3  # the third return is an R_d message
    return steps


def _expected(steps: list[dict], monkeypatch) -> tuple[list, set]:
    """CarrierCommand's outputs for ``steps``, and the branches its laws took: (schedule, tier
    or None) of the deployed laws, ('pid', saturated, integrated) of the PID (for e != 0)."""
    import models.speed_controller as sc

    branches: set = set()
    names = {id(sc._ESC_SCHEDULE): "esc", id(sc._LOOKUP_SCHEDULE): "lookup",
             id(sc._ESC_ONLY_SCHEDULE): "esc-only"}
    scheduled = sc._scheduled

    def spy(u, schedule):
        tier = next((i for i, (bound, _) in enumerate(schedule) if abs(u) < bound), None)
        branches.add((names[id(schedule)], tier))
        return scheduled(u, schedule)

    monkeypatch.setattr(sc, "_scheduled", spy)
    model = CarrierCommand("thesis-deployed", 0.0)
    controller, lateral, out = "thesis-deployed", 0.0, []
    for step in steps:
        controller = step.get("controller", controller)
        lateral = step.get("lateral_speed", lateral)
        model.configure(controller, lateral)
        law = model.law
        before = getattr(law, "integral", None)
        out.append(model.step(step["R"], step["R_ref"], Mode(step["mode"]), step["v_protect"],
                              step["hold_lateral"], step["heading"], step["h"]))
        if before is not None and step["mode"] != Mode.PROTECT and step["R"] != step["R_ref"]:
            branches.add(("pid", abs(out[-1][0]) == law.params.u_max, law.integral != before))
    return out, branches


def _run(inst: Instance, steps: list[dict], t: float = 0.0) -> tuple[list, float]:
    out = []
    for step in steps:
        values = {k: v for k, v in step.items() if k != "h"}
        inst.set(**values)
        inst.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step["h"])
        t += step["h"]
        out.append(inst.outputs())
    return out, t


def test_the_c_fmu_computes_what_the_python_model_does_bit_for_bit(inst, monkeypatch):
    """Step by step against models.speed_controller.CarrierCommand (what the Python FMU runs),
    through every tier of each schedule (and exactly at its bounds), the PID's anti-windup,
    protection, lateral motion and changes of each tunable parameter. Equal to the bit: the C
    code repeats Python's operations in Python's order (and sin is the same libm's)."""
    steps = _inputs(seed=7, n=3000) + _at_the_bounds()
    expected, branches = _expected(steps, monkeypatch)
    inst.start()
    got, _ = _run(inst, steps)
    assert got == expected
    # Every path was taken, so the equality says something about each.
    assert branches == {("esc", i) for i in (0, 1, 2, 3, 4, None)} | {
        ("lookup", i) for i in range(3)} | {("esc-only", i) for i in (0, 1, 2, 3, 4, None)} | {
        ("pid", False, True), ("pid", True, False), ("pid", True, True)}
    assert {s["mode"] for s in steps} == {0, 1, 2} and {v_y for _, v_y, _ in got} != {0.0}


def test_its_state_survives_serialization_and_reset(inst):
    """fmi2GetFMUstate/fmi2SerializeFMUstate mid-run, then the rest again from the bytes; and
    fmi2Reset gives a fresh instance's run."""
    steps = _inputs(seed=11, n=600)
    inst.start(controller="thesis-esc-only")
    first, t = _run(inst, steps[:300])
    state = inst.fmu.getFMUstate()
    blob = bytes(inst.fmu.serializeFMUstate(state))
    inst.fmu.freeFMUstate(state)
    rest, _ = _run(inst, steps[300:], t)
    restored = inst.fmu.deSerializeFMUstate(blob)
    inst.fmu.setFMUstate(restored)
    inst.fmu.freeFMUstate(restored)
    again, _ = _run(inst, steps[300:], t)
    assert again == rest and len(set(rest)) > 10
    inst.fmu.reset()
    inst.start(controller="thesis-esc-only")
    assert _run(inst, steps[:300])[0] == first
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.deSerializeFMUstate(blob[:-1])
    assert "not a state of this FMU" in inst.messages[-1][2]


def test_fmpy_and_a_c_host_run_it_alone(c_pid, tmp_path):
    """FMPy's simulate_fmu and the tests' C host (a process without Python) give the model's
    trajectory for constant inputs: the PID closing a 1 m error under a 0.4 rad heading."""
    start = {"controller": "pid", "R": 3.0, "R_ref": 2.0, "heading": 0.4, "mode": 1}
    r = simulate_fmu(str(c_pid), start_values=start, stop_time=3.0, output_interval=0.1,
                     output=["v_x", "v_y", "w_z"])
    model = CarrierCommand("pid")
    expected = [(0.0, 0.0, 0.0)] + [model.step(3.0, 2.0, Mode.ESC, 0.0, True, 0.4, 0.1)
                                    for _ in range(30)]
    assert [tuple(row)[1:] for row in r] == expected
    unzipped = tmp_path / "unzipped"
    zipfile.ZipFile(c_pid).extractall(unzipped)
    md = read_model_description(str(c_pid))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [f"s:{vr['controller']}=pid", f"r:{vr['R']}=3.0", f"r:{vr['R_ref']}=2.0",
            f"r:{vr['heading']}=0.4", f"i:{vr['mode']}=1",
            *(f"out:r:{vr[n]}:{n}" for n in ("v_x", "v_y", "w_z"))]
    csv_path = tmp_path / "c.csv"
    subprocess.run([str(host(tmp_path)), str(unzipped), "SpeedControllerC", md.guid, "3.0", "0.1",
                    str(csv_path), *args], check=True, capture_output=True, timeout=60)
    rows = [line.split(",") for line in csv_path.read_text().splitlines()[1:]]
    assert [tuple(float(v) for v in row[1:]) for row in rows] == expected  # %.17g: exact


# --- refusals --------------------------------------------------------------------------------
def test_an_unknown_controller_is_refused_with_fmi2error_and_a_logged_reason(inst):
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2SetString failed with status 3"):
        inst.set(controller="thesis-deploy")
    assert inst.messages[-1] == (
        fmpy2.fmi2Error, "logStatusError",
        "unknown controller 'thesis-deploy'; valid: thesis-deployed, thesis-esc-only, pid")
    assert inst.fmu.getString([inst.vr["controller"]]) == [b"thesis-deployed"]  # kept
    with pytest.raises(FMICallException):  # fmi2Error: the instance is not used further
        inst.fmu.exitInitializationMode()
    assert "not allowed when the instance is failed" in inst.messages[-1][2]


def test_a_mode_outside_the_supervisors_fails_the_step_with_its_reason(inst):
    inst.start()
    inst.set(mode=3)
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert "mode 3 is not 0 (look-up), 1 (ESC) or 2 (protection)" in inst.messages[-1][2]


def test_the_master_reports_the_c_fmus_reason_for_an_unknown_controller(systems, tmp_path,
                                                                       capsys):
    """Before the run, one line naming the component, the value and the FMU's own reason; at
    an event, the failure names the component, the time and the reason."""
    reason = "unknown controller 'bogus'; valid: thesis-deployed, thesis-esc-only, pid"
    path = scenario_file(systems["c"], "default.yaml", tmp_path, stop_time=2.0)
    assert main(["run", str(path), "--set", "pid.controller=bogus", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "component pid rejected its parameters (controller='bogus')" in err and reason in err
    s = scenario_on(systems["c"], "default.yaml", tmp_path, stop_time=2.0,
                    events=[{"t": 1.0, "set": {"pid.controller": "bogus"}}])
    with pytest.raises(SimulationFailedError) as failed:
        simulate(s)
    f = failed.value.failure
    assert (f["component"], f["time_s"]) == ("pid", 1.0) and reason in f["reason"]
    assert len(failed.value.results["time"]) == 11  # the rows up to the failure are kept
