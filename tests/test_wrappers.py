"""The wrappers in fmus/ are ordinary modules, each FMU bundles only what its wrapper imports,
and every variable declares its unit, range and description in modelDescription.xml."""

from __future__ import annotations

import ast
import importlib
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmus.build import WRAPPERS, model_modules

from .fmu_helpers import ours, ours3

TRAINING_OR_DESIGN = {"ei_training", "pid_design", "calibration", "collect", "closed_loop"}
DESIGN_PACKAGES = {"sklearn", "control", "scipy", "matplotlib"}


@pytest.mark.parametrize("name", sorted(WRAPPERS))
def test_each_wrapper_is_an_ordinary_importable_module(name):
    module = importlib.import_module(f"fmus.{WRAPPERS[name].stem}")
    slave = getattr(module, name)(instance_name="check")
    assert slave.to_xml().tag == "fmiModelDescription"


def _bundled_modules(fmu: Path) -> dict[str, str]:
    with zipfile.ZipFile(fmu) as z:
        return {Path(n).stem: z.read(n).decode() for n in z.namelist()
                if "_models/" in n and n.endswith(".py")}


@pytest.mark.parametrize("fmi", [2, 3])
def test_each_fmu_bundles_exactly_the_model_modules_its_wrapper_imports(fmi):
    for name, fmu in (ours() if fmi == 2 else ours3()).items():
        bundled = _bundled_modules(fmu)
        assert set(bundled) - {"__init__"} == set(model_modules(WRAPPERS[name])), name
        assert not TRAINING_OR_DESIGN & set(bundled), name
        for module, text in bundled.items():
            top = {n.split(".")[0] for node in ast.walk(ast.parse(text))
                   for n in ([a.name for a in node.names] if isinstance(node, ast.Import) else
                             [node.module] if isinstance(node, ast.ImportFrom) and node.module
                             else [])}
            # scipy may appear only inside a design-time function (offline fits), never at
            # module level: the runtime-deps test blocks it while the FMUs step.
            assert not (top & DESIGN_PACKAGES - {"scipy"}), (name, module, top)


def test_the_sensor_bundles_no_controller_and_the_carrier_no_sensor():
    sensor, carrier = set(model_modules(WRAPPERS["LidarSensor"])), set(
        model_modules(WRAPPERS["Carrier"]))
    assert "esc" not in sensor and "speed_controller" not in sensor
    assert carrier == {"carrier", "stateful"}


@pytest.mark.parametrize("fmi", [2, 3])
def test_every_real_declares_a_defined_unit_and_every_variable_a_description(fmi):
    for name, fmu in (ours() if fmi == 2 else ours3()).items():
        md = read_model_description(str(fmu), validate=True)
        defined = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            if v.causality == "independent":
                continue
            assert v.description, (name, v.name)
            if v.type in ("Real", "Float64"):
                assert v.unit in defined, (name, v.name, v.unit)


def test_declared_ranges_reach_the_model_description():
    md = read_model_description(str(ours()["LidarSensor"]))
    v = {x.name: x for x in md.modelVariables}
    assert (v["R"].unit, float(v["R"].min), float(v["R"].max)) == ("m", 0.0, 10.0)
    assert (float(v["PN"].min), float(v["PN"].max)) == (0.0, 20.0)
    assert (float(v["gain"].min), float(v["gain"].max)) == (0.0, 10.0)
    m = {x.name: x for x in read_model_description(str(ours()["ModelGuidedESC"])).modelVariables}
    assert (int(m["mode"].min), int(m["mode"].max)) == (0, 2)


def test_two_of_our_fmus_in_one_process_each_run_their_own_plumbing():
    from cosim.run import simulate

    ours()
    simulate(Path(__file__).parents[1] / "scenarios" / "default.yaml", stop_time=1.0)
    plumbing = [m for m in sys.modules if m.startswith("lidar_esc_") and m.endswith("_fmi")]
    assert len({m.split("_")[2] for m in plumbing}) == 5, plumbing


def test_a_set_writes_the_attributes_or_through_a_property_and_refuses_another_type():
    """Our slaves' set_* put a host's values straight into the instance (one dict update),
    except a name the class defines as a property, or a class with its own __setattr__,
    which go through it."""
    from fmus.lidar_esc_carrier import Carrier

    class Watched(Carrier):
        seen: list = []

        @property
        def v_y(self):
            return self._v_y

        @v_y.setter
        def v_y(self, value):
            self.seen.append(value)
            self._v_y = value

    class Logged(Carrier):
        seen: list = []

        def __setattr__(self, name, value):
            if name == "w_z":
                self.seen.append(value)
            super().__setattr__(name, value)

    for cls in (Carrier, Watched, Logged):
        slave = cls(instance_name="c")
        refs = {name: vr for vr, name in slave._names[type(slave.vars[0])].items()}
        vrs = [refs["v_x"], refs["v_y"], refs["w_z"]]
        for values in ([0.1, 0.2, 0.3], [0.4, 0.5, 0.6]):  # the second from the kept names
            slave.set_real(vrs, values)
            assert [slave.v_x, slave.v_y, slave.w_z] == values
            assert slave.get_real(vrs) == values
        with pytest.raises(TypeError, match="is not of type"):
            slave.set_integer(vrs[:1], [1])
    assert Watched.seen == [0.0, 0.2, 0.5]  # its start value (declare), then both sets
    assert Logged.seen == [0.0, 0.3, 0.6]
