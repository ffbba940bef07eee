"""Boxes from other tools fill the slots (issue 33): a variables: map, optional slot variables,
subsystems, every gap at once, portable scenarios, one replace rule, pythonfmu classes built as
pythonfmu builds them, and errors that keep their reason. The foreign boxes are C FMUs named
as OpenModelica and Simulink name their blocks (tests/c/blocks_fmu2.c): Feedback (u1, u2 ->
y), PID (u -> y, pid.k, pid.Ti) and Integrator (In1 -> Out1, Integrator.InitialCondition)."""

from __future__ import annotations

import csv
import json
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError, Note, SystemWarning
from cosim.instances import InstancePool
from cosim.run import run_scenario
from cosim.scenario import load_scenario, with_parameters
from cosim.system import load_system
from lidar_esc.cli import main

from .c_build import block_fmu
from .fmu_helpers import FAULT, REPO, ours

SYSTEMS = REPO / "scenarios" / "systems"
LOOP = SYSTEMS / "loop.yaml"
DEFAULT = REPO / "scenarios" / "default.yaml"


@pytest.fixture(scope="module")
def boxes(tmp_path_factory) -> dict[str, Path]:
    ours()
    tmp = tmp_path_factory.mktemp("boxes")
    made = {name: block_fmu(tmp, name) for name in ("Feedback", "PID", "Integrator")}
    # The pid slot as two foreign blocks: e = R - R_ref, v_x = k (e + xi / Ti).
    made["pid_blocks"] = _write(tmp / "pid_blocks.yaml", f"""\
        description: a Feedback and a PID of another tool
        inputs: {{R: m, R_ref: m}}
        outputs: {{v_x: m/s}}
        components:
          err: {{fmu: {made['Feedback']}}}
          ctrl: {{fmu: {made['PID']}, parameters: {{pid.k: 0.1, pid.Ti: 1.0e6}}}}
        connections:
          - R -> err.u1
          - R_ref -> err.u2
          - err.y -> ctrl.u
          - ctrl.y -> v_x
        """)
    made["carrier_map"] = _write(tmp / "loop_integrator.yaml", f"""\
        base: {LOOP}
        components:
          carrier: {{fmu: {made['Integrator']},
                    variables: {{v_x: In1, x: Out1, x0: Integrator.InitialCondition}}}}
        """)
    return made


@pytest.fixture(scope="module")
def pool():
    with InstancePool() as p:
        yield p


def _write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


def _columns(run: Path) -> dict[str, np.ndarray]:
    with (run / "results.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def _quiet_run(*args, **kwargs) -> dict:
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        summary = run_scenario(*args, progress=False, plot=False, **kwargs)
    summary["warnings"] = [str(w.message) for w in seen
                           if issubclass(w.category, SystemWarning | Note)]
    return summary


def test_a_map_puts_a_foreign_integrator_in_the_carrier_slot_under_the_slots_names(
        boxes, pool, tmp_path):
    summary = _quiet_run(DEFAULT, tmp_path / "run", stop_time=20.0, system=boxes["carrier_map"],
                         instances=pool)
    assert summary["status"] == "completed"
    c = _columns(tmp_path / "run")
    assert "carrier.x" in c and "carrier.Out1" not in c and "carrier.y" not in c
    # default.yaml's carrier.x0 reaches Integrator.InitialCondition; x' = v_x, by Euler.
    assert c["carrier.x"][0] == 7.5
    np.testing.assert_allclose(np.diff(c["carrier.x"]), 0.1 * c["pid.v_x"][1:], atol=1e-12)
    assert np.ptp(c["carrier.x"]) > 0.1  # it moved
    # The absent optional outputs y and heading hold their defaults in what they fed.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SystemWarning)  # the unit-less ends, as above
        s = load_scenario(DEFAULT, system=boxes["carrier_map"])
    assert s.initial_values()[("sensor", "y")] == 0.0
    assert s.initial_values()[("pid", "heading")] == 0.0
    # An export names the FMU's own variables: SSP has no maps.
    from cosim.ssp import ssd_document

    ssd = ssd_document(s.system, s.initial_values(), 0.0, 1.0)
    text = __import__("xml.etree.ElementTree", fromlist=["x"]).tostring(ssd).decode()
    assert 'endElement="carrier" endConnector="In1"' in text
    assert 'name="Integrator.InitialCondition"' in text and 'name="x0"' not in text


def test_a_subsystem_of_two_foreign_blocks_fills_the_pid_slot(boxes, pool, tmp_path):
    summary = _quiet_run(DEFAULT, tmp_path / "run", stop_time=20.0,
                         swaps={"pid": str(boxes["pid_blocks"])}, instances=pool)
    assert summary["status"] == "completed"
    # default.yaml's pid.controller names our SpeedController's own parameter: one note.
    notes = [w for w in summary["warnings"] if "pid.controller" in w]
    assert len(notes) == 1 and "dropped" in notes[0] and "not in slot pid's contract" in notes[0]
    c = _columns(tmp_path / "run")
    assert {"pid.err.y", "pid.ctrl.y", "pid.v_x"} <= set(c) and "pid.v_y" not in c
    np.testing.assert_array_equal(c["pid.v_x"], c["pid.ctrl.y"])  # a connector is an alias
    np.testing.assert_array_equal(c["pid.err.y"][1:], c["sensor.R"][1:] - c["esc.R_ref"][1:])
    assert summary["scenario"]["components"]["pid.ctrl"]["parameters"] == {"pid.k": 0.1,
                                                                          "pid.Ti": 1.0e6}
    # Inner names reach --set, events and records; absent outputs hold their defaults.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SystemWarning)
        s = load_scenario(DEFAULT, swaps={"pid": str(boxes["pid_blocks"])},
                          sets=["sensor.od=0.6"])
    s = with_parameters(s, {"pid.ctrl.pid.Ti": 500}, "test")
    assert s.parameters[("pid.ctrl", "pid.Ti")] == 500.0
    assert s.initial_values()[("carrier", "v_y")] == 0.0
    assert ("pid", "v_x") in s.record and ("pid.ctrl", "y") in s.record


def test_the_example_subsystem_of_plain_blocks_tracks_r_ref(pool, tmp_path):
    summary = _quiet_run(DEFAULT, tmp_path / "run", stop_time=10.0, instances=pool,
                         swaps={"pid": str(REPO / "examples" / "pid_blocks.yaml")})
    assert summary["status"] == "completed"
    c = _columns(tmp_path / "run")
    e = c["sensor.R"] - c["esc.R_ref"]
    np.testing.assert_allclose(c["pid.v_x"][1:], 0.05 * e[1:], rtol=1e-4, atol=1e-9)


def test_check_system_lists_every_gap_of_a_foreign_pid_dropped_straight_in(boxes, capsys):
    assert main(["check-system", str(LOOP), "--swap", f"pid={boxes['PID']}"]) == 3
    out = capsys.readouterr().out
    assert "pid (PID.fmu, FMI 2.0): slot pid: 3 gaps" in out
    for gap in ("no input R (Real in m: measured range)", "no input R_ref (Real in m: range "
                "reference)", "no output v_x (Real in m/s: x velocity command, + toward the "
                "target)"):
        assert f"gap: {gap}" in out
    assert "absent: mode (left unconnected)" in out and "w_z (its readers get 0.0)" in out
    # A run says it all in one line, with the box's own names and the two ways to fit it.
    assert main(["check", str(DEFAULT), "--swap", f"pid={boxes['PID']}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "3 gaps: no input R (" in err
    assert "its inputs: u; its outputs: y" in err and "variables: {SLOT: OWN}" in err


def test_a_slot_filled_by_instances_of_other_names_fails_its_check(boxes, tmp_path, capsys):
    import yaml

    doc = yaml.safe_load(LOOP.read_text())
    doc["contracts"] = str(REPO / "scenarios" / "contracts" / "loop.yaml")
    doc["components"] = {n: {"fmu": str(ours()[Path(c["fmu"]).stem])}
                         for n, c in doc["components"].items() if n != "pid"}
    doc["components"].update(err={"fmu": str(boxes["Feedback"])},
                             ctrl={"fmu": str(boxes["PID"])})
    doc["connections"] = [c for c in doc["connections"] if "pid." not in str(c)] + [
        "sensor.R -> err.u1", "esc.R_ref -> err.u2", "err.y -> ctrl.u", "ctrl.y -> carrier.v_x"]
    system = tmp_path / "split.yaml"
    system.write_text(yaml.safe_dump(doc))
    assert main(["check-system", str(system)]) == 3
    out = capsys.readouterr().out
    assert "slot pid: unfilled: no component fills it; ctrl, err fill no slot" in out
    with pytest.raises(ConfigError, match="slot pid of the contracts is unfilled"):
        load_system(system)


def test_the_ssp_export_of_a_composite_system_runs_back_to_the_same_results(boxes, tmp_path):
    scenario = _write(tmp_path / "s.yaml", f"""\
        system: {tmp_path / 'composite.yaml'}
        stop_time: 10.0
        parameters: {{sensor.target: wooden_door, carrier.x0: 7.5}}
        seed: 3
        """)
    _write(tmp_path / "composite.yaml", f"""\
        base: {boxes['carrier_map']}
        components:
          pid: {{system: {boxes['pid_blocks']}}}
        """)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SystemWarning)
        assert main(["run", str(scenario), "--out", str(tmp_path / "yaml")]) == 0
        assert main(["export", "--scenario", str(scenario), "--out", str(tmp_path / "x")]) == 0
        ssp = tmp_path / "x" / "lidar_esc.ssp"
        assert main(["run", str(ssp), "--stop-time", "10", "--out", str(tmp_path / "ssp")]) == 0
    assert (tmp_path / "ssp" / "results.csv").read_bytes() == \
        (tmp_path / "yaml" / "results.csv").read_bytes()
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp), validate=True)  # SSP 1.0's schema; FMPy reads it nested
    assert [e.name for e in ssd.system.elements if hasattr(e, "elements")] == ["pid"]


def _scenario_names() -> tuple[dict, list]:
    """The parameters and events of every scenario of scenarios/ (the first value of each
    name), as one scenario's."""
    import yaml

    params, events = {}, []
    for path in sorted((REPO / "scenarios").rglob("*.yaml")):
        doc = yaml.safe_load(path.read_text())
        if not isinstance(doc, dict) or "system" not in doc or "grid" in doc:
            continue
        for ref, value in (doc.get("parameters") or {}).items():
            params.setdefault(ref, value)
        events += [e for e in doc.get("events") or [] if e not in events]
    return params, events


@pytest.mark.parametrize("swap", ["python", "pid_blocks", "carrier_map"])
def test_every_scenarios_names_apply_or_drop_on_any_box_that_fills_the_slot(boxes, tmp_path,
                                                                              swap):
    params, events = _scenario_names()
    assert len(params) >= 10 and len(events) >= 3
    scenario = tmp_path / "all.yaml"
    scenario.write_text(json.dumps({"system": str(LOOP), "stop_time": 1.0,
                                    "parameters": params, "events": events}))
    options = {"python": {"system": SYSTEMS / "loop_python.yaml"},
               "pid_blocks": {"swaps": {"pid": str(boxes["pid_blocks"])}},
               "carrier_map": {"system": boxes["carrier_map"]}}[swap]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        s = load_scenario(scenario, **options)
    dropped = {str(w.message).split(": ")[2].split(" ")[0] for w in seen
               if "dropped" in str(w.message)}
    kept = {f"{c}.{v}" for c, v in s.parameters}
    assert kept | dropped == set(params) and not kept & dropped
    expected = {"python": set(), "pid_blocks": {"pid.controller", "pid.lateral_speed"},
                "carrier_map": set()}[swap]  # the map names the integrator's x0
    assert dropped == expected


def test_base_and_swap_replace_a_component_by_one_rule(boxes, tmp_path):
    base = _write(tmp_path / "base.yaml", f"""\
        base: {LOOP}
        components:
          pid: {{fmu: {ours()['SpeedController']}, slot: pid,
                parameters: {{controller: pid, lateral_speed: 0.1}}}}
        """)
    derived = _write(tmp_path / "derived.yaml", f"""\
        base: {base}
        components:
          pid: {{python: fmus.lidar_esc_pid:SpeedController,
                parameters: {{controller: thesis-deployed}}}}
        """)
    by_base = load_system(derived)
    by_swap = load_system(base, swaps={"pid": "python:fmus.lidar_esc_pid:SpeedController"})
    # The slot and the parameters stay (the new entry's own win), the implementation goes.
    assert by_base.members["pid"].slot == by_swap.members["pid"].slot == "pid"
    assert by_base.members["pid"].parameters == {"controller": "thesis-deployed",
                                                 "lateral_speed": 0.1}
    assert by_swap.members["pid"].parameters == {"controller": "pid", "lateral_speed": 0.1}
    # A kept parameter the new box has no variable of goes, with the same note either way.
    over = _write(tmp_path / "over.yaml", f"base: {base}\ncomponents:\n"
                                          f"  pid: {{system: {boxes['pid_blocks']}}}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SystemWarning)
        a = load_system(over)
        b = load_system(base, swaps={"pid": str(boxes["pid_blocks"])})
    notes = [[w.split(": ", 2)[2] for w in s.notes] for s in (a, b)]
    assert notes[0] == notes[1] and len(notes[0]) == 2
    assert "parameter controller of the component it replaces is not a variable of " \
           "system:pid_blocks.yaml" in notes[0][0]


def test_build_fmus_builds_a_plain_pythonfmu_class_as_pythonfmu_does(tmp_path, capsys):
    plain = _write(tmp_path / "gain.py", """\
        from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


        class Gain(Fmi2Slave):
            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.u, self.y, self.k = 1.5, 0.0, 2.0
                self.register_variable(Real("u", causality=Fmi2Causality.input))
                self.register_variable(Real("y", causality=Fmi2Causality.output))
                self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))

            def do_step(self, t, h):
                self.y = self.k * self.u
                return True
        """)
    assert main(["build-fmus", str(plain), "--out", str(tmp_path / "b")]) == 0
    fmu = tmp_path / "b" / "Gain.fmu"
    with zipfile.ZipFile(fmu) as z:
        assert "resources/gain.py" in z.namelist()  # pythonfmu's layout, nothing of ours
        assert not any("models" in n for n in z.namelist())
    # The FMU and the class in-process give the same y.
    for kind, ref in (("fmu", str(fmu)), ("python", f"{plain.name}:Gain")):
        system = _write(tmp_path / f"{kind}.yaml", f"components:\n  g: {{{kind}: {ref}}}\n")
        run = tmp_path / f"run_{kind}"
        assert main(["run", str(_write(tmp_path / f"{kind}_s.yaml", f"system: {system}\n"
                                       "stop_time: 0.3\n")), "--out", str(run)]) == 0
        assert _columns(run)["g.y"][-1] == 3.0


def test_an_in_process_exception_names_its_file_and_line_and_logs_its_traceback(tmp_path):
    module = _write(tmp_path / "faulty.py", FAULT)
    system = _write(tmp_path / "sys.yaml", "components:\n  f: {python: faulty.py:Faulty}\n")
    scenario = _write(tmp_path / "s.yaml", f"system: {system}\nstop_time: 1.0\n"
                                           "parameters: {f.fail_at: 0.3}\n")
    summary = run_scenario(scenario, tmp_path / "run", progress=False, plot=False)
    line = next(i for i, text in enumerate(module.read_text().splitlines(), start=1)
                if "injected fault" in text)
    reason = summary["failure"]["reason"]
    assert summary["status"] == "failed"  # in the class's words, none of FMI's
    assert reason == f"do_step raised RuntimeError('injected fault') at {module} line {line} " \
                     "(in do_step)"
    log = (tmp_path / "run" / "fmu.log").read_text()
    assert "Traceback (most recent call last):" in log and f'line {line}, in do_step' in log
    assert 'raise RuntimeError("injected fault")' in log
    # do_step returning False ends the run as pythonfmu's fmi2Discard does, told in its words.
    stopped = run_scenario(scenario, tmp_path / "stop", progress=False, plot=False,
                           sets=["f.mode=1"])
    assert stopped["status"] == "terminated"
    assert stopped["failure"]["reason"] == "asked to stop (do_step returned False)"
    with pytest.raises(ConfigError, match=r"component f rejected its parameters .*: "
                                          r"exit_initialization_mode raised ValueError"
                                          r"\('fail_at must be >= 0'\) at .*faulty\.py line"):
        run_scenario(scenario, tmp_path / "refused", progress=False, plot=False,
                     sets=["f.fail_at=-1"])


def test_an_invalid_model_description_keeps_fmpys_reason_and_an_undefined_unit_passes(
        boxes, tmp_path, capsys):
    def edited(name: str, old: str, new: str) -> Path:
        out = tmp_path / f"{name}.fmu"
        with zipfile.ZipFile(boxes["PID"]) as zin, zipfile.ZipFile(out, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item)
                if item.filename == "modelDescription.xml":
                    data = data.replace(old.encode(), new.encode(), 1)
                zout.writestr(item, data)
        return out

    bad = edited("schema", 'causality="parameter"', 'causality="parameter" bogus="1"')
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err  # FMPy's schema lines, not just its heading (issue 33)
    assert "invalid modelDescription.xml: Failed to validate modelDescription.xml: ERROR " \
           "(line 10, column 0): Element 'ScalarVariable', attribute 'bogus': The attribute " \
           "'bogus' is not allowed." in err
    unitless = edited("unit", '<Real start="1"/>', '<Real unit="1" start="1"/>')
    assert main(["info", str(unitless)]) == 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'The unit "1" of variable "pid.k"' in err


# --- hostile: what a map, a subsystem or a contract gets wrong, in one line, exit 2 ----------
def _sub(tmp: Path, boxes, body: str, name: str = "sub.yaml") -> Path:
    return _write(tmp / name, f"components:\n  err: {{fmu: {boxes['Feedback']}}}\n"
                              f"  ctrl: {{fmu: {boxes['PID']}}}\n" + body)


def _swap_check(tmp: Path, path: Path) -> list[str]:
    return ["check-system", str(LOOP), "--swap", f"pid={path}"]


WIRES = ("connections: [R -> err.u1, R_ref -> err.u2, err.y -> ctrl.u, ctrl.y -> v_x]\n")
HOSTILE = [
    ("subsystem-connector-feeds-nothing", lambda t, b: _swap_check(t, _sub(t, b, (
        "inputs: {R: m, R_ref: m, extra: m}\noutputs: {v_x: m/s}\n" + WIRES))),
     ["sub.yaml", "connector extra feeds none of its components"]),
    ("subsystem-unknown-connector", lambda t, b: _swap_check(t, _sub(t, b, (
        "inputs: {R: m}\noutputs: {v_x: m/s}\n" + WIRES))),
     ["sub.yaml", "no connector 'R_ref'", "inputs or outputs"]),
    ("subsystem-passes-through", lambda t, b: _swap_check(t, _sub(t, b, (
        "inputs: {R: m, R_ref: m}\noutputs: {v_x: m/s}\nconnections: [R -> v_x]\n"))),
     ["'R -> v_x'", "joins two connectors"]),
    ("subsystem-output-fed-twice", lambda t, b: _swap_check(t, _sub(t, b, (
        "inputs: {R: m, R_ref: m}\noutputs: {v_x: m/s}\n"
        "connections: [R -> err.u1, R_ref -> err.u2, err.y -> ctrl.u, ctrl.y -> v_x, "
        "err.y -> v_x]\n"))), ["output connector v_x is fed twice"]),
    ("subsystem-includes-itself", lambda t, b: _swap_check(t, _write(t / "self.yaml", (
        "inputs: {R: m}\noutputs: {v_x: m/s}\ncomponents:\n  me: {system: self.yaml}\n"
        "connections: [R -> me.R, me.v_x -> v_x]\n"))), ["self.yaml", "nest more than 8 deep"]),
    ("subsystem-component-with-a-slot", lambda t, b: _swap_check(t, _write(t / "s.yaml", (
        f"components:\n  err: {{fmu: {b['Feedback']}, slot: pid}}\n"))),
     ["components.err.slot", "fill no slot"]),
    ("subsystem-is-a-system-file", lambda t, b: _swap_check(t, LOOP),
     ["loop.yaml", "unknown key"]),
    ("map-unknown-own-variable", lambda t, b: ["check-system", str(_write(t / "m.yaml", (
        f"base: {LOOP}\ncomponents:\n  carrier: {{fmu: {b['Integrator']}, "
        "variables: {v_x: In1, x: out1}}\n")))],
     ["m.yaml", "components.carrier.variables.x", "has no variable 'out1'", "'Out1'"]),
    ("map-one-own-variable-twice", lambda t, b: ["check-system", str(_write(t / "m.yaml", (
        f"base: {LOOP}\ncomponents:\n  carrier: {{fmu: {b['Integrator']}, "
        "variables: {v_x: In1, x: Out1, y: Out1}}\n")))], ["x and y both map 'Out1'"]),
    ("map-hides-an-own-output", lambda t, b: ["check-system", str(_write(t / "m.yaml", (
        f"base: {LOOP}\ncomponents:\n  pid: {{fmu: {b['PID']}, "
        "variables: {R: u, y: pid.k}}\n")))], ["variables.y", "its own output y", "y_own: y"]),
    ("map-on-a-subsystem", lambda t, b: ["check-system", str(_write(t / "m.yaml", (
        f"base: {LOOP}\ncomponents:\n  pid: {{system: {b['pid_blocks']}, "
        "variables: {v_x: y}}\n")))], ["components.pid.variables", "takes no map"]),
    ("contract-optional-output-without-default", lambda t, b: ["check-system", str(_write(
        t / "c.yaml", (f"base: {LOOP}\ncontracts: {_contract(t, 'optional: true')}\n")))],
     ["slots.carrier.variables.y", "an optional output needs a 'default'"]),
    ("contract-default-of-the-wrong-type", lambda t, b: ["check-system", str(_write(
        t / "c.yaml", (f"base: {LOOP}\ncontracts: "
                       f"{_contract(t, 'optional: true, default: yes')}\n")))],
     ["slots.carrier.variables.y.default", "True is not a Real value"]),
    ("contract-default-on-a-required-variable", lambda t, b: ["check-system", str(_write(
        t / "c.yaml", f"base: {LOOP}\ncontracts: {_contract(t, 'default: 0.0')}\n"))],
     ["slots.carrier.variables.y.default", "only an optional output has a default"]),
    ("build-fmus-not-a-slave", lambda t, b: ["build-fmus", str(_write(t / "plain.py", (
        "class NotASlave:\n    pass\n"))), "--out", str(t / "b")],
     ["plain.py", "pythonfmu cannot build it", "No child class of Fmi2Slave"]),
    ("build-fmus-fmi3-of-an-fmi2-class", lambda t, b: ["build-fmus", str(_write(t / "p.py", (
        "from pythonfmu import Fmi2Slave\n\n\nclass P(Fmi2Slave):\n    pass\n"))),
        "--fmi-version", "3", "--out", str(t / "b")], ["p.py", "no class derives from "
                                                        "pythonfmu3's Fmi3Slave"]),
]


def _contract(tmp: Path, y: str) -> Path:
    """The loop's contracts with the carrier's y changed to ``{causality, type, unit, y}``."""
    text = (REPO / "scenarios" / "contracts" / "loop.yaml").read_text()
    old = "      y: {causality: output, type: Real, unit: m, optional: true, default: 0.0, " \
          "description: y position}"
    assert old in text
    path = tmp / "contracts.yaml"
    path.write_text(text.replace(old, f"      y: {{causality: output, type: Real, unit: m, {y}}}"))
    return path


@pytest.mark.parametrize("case, build, needles", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_a_bad_map_subsystem_or_contract_is_one_line(case, build, needles, boxes, tmp_path,
                                                     capsys):
    argv = build(tmp_path, boxes)
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    for needle in needles:
        assert needle in err[0], f"{needle!r} not in {err[0]!r}"
