import json
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from .fmu_helpers import REPO, build_foreign, ours

INPUTS = {
    "LidarSensor": {"x": 7.0, "od": 1.3},
    "EIClassifier": {"R": 2.0, "I": 420.0, "beta": 1680.0, "PN": 20.0, "FOV": 0.7, "valid": True},
    "ModelGuidedESC": {"R": 2.0, "I": 420.0, "PN": 19.0, "FOV": 0.66, "valid": True, "EI": 3,
                       "method": "improved"},
    "SpeedController": {"R": 2.5, "R_ref": 2.0, "mode": 1, "controller": "pid"},
    "Carrier": {"v_x": 0.4, "w_z": 0.2},
}


@pytest.fixture(scope="module")
def fmus():
    return ours()


@pytest.mark.parametrize("name", list(INPUTS))
def test_fmu_passes_fmpy_validate(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    assert md.fmiVersion == "2.0" and md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate


class Instance:
    def __init__(self, path, tmp):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        d = extract(str(path), unzipdir=str(tmp / self.md.modelName))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=d,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName="t")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, values):
        for name, value in values.items():
            v = self.vars[name]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[v.type]
            setter([v.valueReference], [value])

    def outputs(self):
        out = []
        for v in self.md.modelVariables:
            if v.causality == "output":
                getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                          "Boolean": self.fmu.getBoolean}[v.type]
                out.append(getter([v.valueReference])[0])
        return out

    def steps(self, n, t0):
        rows = []
        for k in range(n):
            self.fmu.doStep(t0 + 0.1 * k, 0.1)
            rows.append(self.outputs())
        return rows


@pytest.mark.parametrize("name", list(INPUTS))
def test_fmu_state_holds_all_internal_state(fmus, name, tmp_path):
    inst = Instance(fmus[name], tmp_path)
    inst.set(INPUTS[name])
    inst.fmu.exitInitializationMode()
    inst.steps(7, 0.0)  # leave the filters, counters and RNG mid-way
    state = inst.fmu.getFMUstate()
    first = inst.steps(12, 0.7)
    inst.fmu.setFMUstate(state)
    again = inst.steps(12, 0.7)
    inst.fmu.freeFMUstate(state)
    assert first == again
    if name in ("LidarSensor", "Carrier"):
        assert len({tuple(r) for r in first}) > 1  # the outputs do change over the steps
    inst.fmu.terminate()
    inst.fmu.freeInstance()


@pytest.mark.parametrize("name, change", [
    ("ModelGuidedESC", {"method": "thesis-deployed"}),
    ("ModelGuidedESC", {"dither_phase": 1.3}),
    ("SpeedController", {"controller": "thesis-deployed"}),
])
def test_a_state_saved_after_a_mid_run_change_restores_into_a_fresh_instance(fmus, tmp_path,
                                                                            name, change):
    """The wrappers keep nothing outside the FMU state: a fresh instance given the state
    serialized after a tunable change steps exactly as the changed one does."""
    inst = Instance(fmus[name], tmp_path / "a")
    inst.set(INPUTS[name])
    inst.fmu.exitInitializationMode()
    inst.steps(8, 0.0)
    inst.set(change)
    inst.steps(6, 0.8)
    blob = inst.fmu.serializeFMUstate(inst.fmu.getFMUstate())
    first = inst.steps(10, 1.4)
    fresh = Instance(fmus[name], tmp_path / "b")
    fresh.set(INPUTS[name])
    fresh.fmu.exitInitializationMode()
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
    assert fresh.steps(10, 1.4) == first
    for i in (inst, fresh):
        i.fmu.terminate()
        i.fmu.freeInstance()


def test_serialized_state_round_trips(fmus, tmp_path):
    inst = Instance(fmus["LidarSensor"], tmp_path)
    inst.set(INPUTS["LidarSensor"])
    inst.fmu.exitInitializationMode()
    inst.steps(3, 0.0)
    blob = inst.fmu.serializeFMUstate(inst.fmu.getFMUstate())
    first = inst.steps(5, 0.3)
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
    assert inst.steps(5, 0.3) == first


def test_ei_fmu_carries_its_weights_and_needs_no_scikit_learn(fmus):
    names = zipfile.ZipFile(fmus["EIClassifier"]).namelist()
    assert any(n.endswith("data/ei_mlp.json") and n.startswith("resources/") for n in names)
    script = textwrap.dedent(f"""
        import sys
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmus["EIClassifier"])!r}, stop_time=0.5, output_interval=0.1,
                         start_values={INPUTS["EIClassifier"]!r}, output=["EI"])
        assert r["EI"][-1] in (1, 2, 3, 4), r
        print("sklearn" in sys.modules, "scipy" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, cwd="/")
    assert out.stdout.split() == ["False", "False"]


FOREIGN = """
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
    import models


    class Foreign(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.y = 0.0
            self.register_variable(Real("y", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))

        def do_step(self, t, h):
            self.y = models.MARKER
            return True
"""


def test_ours_run_next_to_an_fmu_that_bundles_a_module_named_models(tmp_path, fmus):
    """A foreign FMU bundling ``models`` is loaded first; our loop still runs, and so does it."""
    pkg = tmp_path / "src" / "models"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("MARKER = 42.0\n")
    (pkg / "sensor.py").write_text("raise ImportError('the foreign models package')\n")
    foreign = build_foreign(tmp_path, "Foreign", FOREIGN, project_files=[pkg])
    script = textwrap.dedent(f"""
        from fmpy import simulate_fmu
        r = simulate_fmu({str(foreign)!r}, stop_time=0.2, output_interval=0.1)
        assert r["y"][-1] == 42.0
        from cosim.run import run_scenario
        s = run_scenario({str(REPO / "scenarios" / "default.yaml")!r}, {str(tmp_path / "o")!r},
                         stop_time=5.0, progress=False)
        assert s["status"] == "completed", s
        r = simulate_fmu({str(foreign)!r}, stop_time=0.2, output_interval=0.1)
        assert r["y"][-1] == 42.0
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=str(tmp_path))
    assert out.stdout.strip() == "ok", out.stderr[-2000:]
    last = (tmp_path / "o" / "results.csv").read_text().splitlines()[-1]
    assert np.isfinite(float(last.split(",")[1]))


def test_model_state_is_json_data_and_refuses_what_it_does_not_know():
    """The FMU state's model part round-trips through JSON without pickle, and decoding builds
    only the FMU's own model classes and plain data."""
    import json

    from fmus.lidar_esc_fmi import decode_state, encode_state
    from models.features import ScanFeatures
    from models.model_guided import ESCComponent, ESCSettings

    esc = ESCComponent(ESCSettings(method="improved"))
    f = ScanFeatures(R=2.0, I=420.0, beta=1680.0, PN=19.0, FOV=0.66, valid=True)
    for k in range(30):
        esc.step(f, 3, 0.1, esc.settings, 0.1 * k)
    twin = decode_state(json.loads(json.dumps(encode_state(esc))), "models")
    outs = [m.step(f, 3, 0.1, m.settings, 3.0 + 0.1 * k) for m in (esc, twin) for k in range(20)]
    assert outs[:20] == outs[20:]
    for bad in ({"$obj": "os:system", "fields": {}}, {"$obj": "models.esc:math", "fields": {}},
                {"$array": [1], "shape": [1], "dtype": "|O"}, {"$code": "x"},
                {"$rng": {"bit_generator": "os"}}):
        with pytest.raises(ValueError):
            decode_state(bad, "models")


GUARD = """
import _ctypes, ctypes, json, sys
from fmus.lidar_esc_fmi import guard_exit

first, second, idle, link = sys.argv[1:]
a, b = (ctypes.CDLL(f"{d}/binaries/linux64/LidarSensor.so") for d in (first, second))
took = [guard_exit(f"{d}/resources", "LidarSensor") for d in (idle, link, first, second)]
took.append(guard_exit(None, "LidarSensor"))
_ctypes.dlclose(b._handle)  # the first binary is NODELETE (GNU-unique symbols), not this one
mapped = any(second in line for line in open("/proc/self/maps"))
took.append(guard_exit(f"{first}/resources", "LidarSensor"))
print(json.dumps([took, mapped]))
"""


def test_the_exit_guard_takes_only_a_loaded_binary_of_this_fmu_each_once_and_pins_none(
        fmus, tmp_path):
    """In a fresh process: an extraction nobody loaded is left alone; a loaded binary is found
    by file identity (here through a symlink) and guarded once; an unloaded binary leaves no
    handler behind (the process exits 0), and after an unload the record starts again."""
    dirs = [tmp_path / name for name in ("first", "second", "idle")]
    for folder in dirs:
        zipfile.ZipFile(fmus["LidarSensor"]).extractall(folder)
    (tmp_path / "link").symlink_to(dirs[0])
    proc = subprocess.run([sys.executable, "-c", GUARD, *map(str, dirs), str(tmp_path / "link")],
                          capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    took, mapped = json.loads(proc.stdout)
    assert took == [False, True, False, True, False, True] and mapped is False
