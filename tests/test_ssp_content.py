"""SSP 1.0 content, read to the letter (issue 34): each feature the master applies, run in our
master and, where libcosim reads it, in libcosim (libcosimpy) with the same results; where
libcosim does not read it, against a hand computation. And every element the master does not
apply is refused by name.

The systems are the tests' C FMUs (tests/c_build.py): Stopper (y = t, echo = 2 u + 1) and
Probe (y = a u + b, z = 2 y; a, b tunable; e_echo = e_in, an Enumeration), in SSPs written
here. libcosim, like our master's Jacobi, sets each input from the outputs at the start of
the step, so at t_k = k h the Probe reads the Stopper's y = t_(k-1). The two engines agree to
1e-15 relative: libcosim steps by h_k = t_(k+1) - t_k, the master by a constant h, so the
Stopper's own clock (t + h) differs in its last bit at some steps.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.run import simulate
from cosim.scenario import load_ssp_scenario
from cosim.transforms import UnitNote

from .c_build import probe_fmu, stopper_fmu
from .unit_fmus import with_units

pytest.importorskip("libcosimpy")
STOP, STEP = 1.0, 0.1
NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("ssp_c")
    probe = probe_fmu(tmp)
    # The same Probe with its u, y and b in metres (for the unit tests).
    metres = with_units(probe, tmp / "ProbeM.fmu", {"m": '<BaseUnit m="1"/>'},
                        {"y": "m", "u": "m", "b": "m"})
    return {"stopper": stopper_fmu(tmp), "probe": probe, "probe_m": metres}


def _connectors(*items: tuple[str, str, str]) -> str:
    return "<ssd:Connectors>" + "".join(
        f'<ssd:Connector name="{n}" kind="{k}">{t}</ssd:Connector>' for n, k, t in items) + \
        "</ssd:Connectors>"


STOPPER_PORTS = _connectors(("y", "output", "<ssc:Real/>"), ("u", "input", "<ssc:Real/>"))
PROBE_PORTS = _connectors(("u", "input", "<ssc:Real/>"), ("y", "output", "<ssc:Real/>"),
                          ("e_in", "input", "<ssc:Integer/>"),
                          ("e_echo", "output", "<ssc:Integer/>"))


def ssp(tmp: Path, fmus: dict, connection: str = "", probe: str = PROBE_PORTS,
        bindings: str = "", units: str = "", files: dict | None = None,
        probe_fmu_name: str = "probe", name: str = "t.ssp", system_extra: str = "") -> Path:
    """Stopper s and Probe p, s.y -> p.u, in an SSP: ``connection`` goes inside that
    ssd:Connection (a transformation), ``bindings`` inside p's ssd:Component."""
    head, _, tail = connection.partition(">") if connection.startswith(" ") else ("", "",
                                                                                 connection)
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} '
           f'version="1.0" name="t"><ssd:System name="top"><ssd:Elements>'
           f'<ssd:Component name="s" source="resources/s.fmu">{STOPPER_PORTS}</ssd:Component>'
           f'<ssd:Component name="p" source="resources/p.fmu">{probe}{bindings}'
           f'</ssd:Component></ssd:Elements><ssd:Connections><ssd:Connection '
           f'startElement="s" startConnector="y" endElement="p" endConnector="u"{head}>'
           f'{tail}</ssd:Connection></ssd:Connections>{system_extra}</ssd:System>{units}'
           f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/>'
           f'</ssd:SystemStructureDescription>')
    path = tmp / name
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(fmus["stopper"], "resources/s.fmu")
        z.write(fmus[probe_fmu_name], "resources/p.fmu")
        for member, text in (files or {}).items():
            z.writestr(member, text)
    return path


def ours(path: Path, record=("p.y",)) -> dict:
    import dataclasses

    s = load_ssp_scenario(path)
    s = dataclasses.replace(s, record=[tuple(r.rsplit(".", 1)) for r in record])
    return simulate(s, algorithm="jacobi")


def libcosim(path: Path, record=("p.y",)) -> dict:
    from cosim.libcosim_run import run_ssp_in_libcosim

    return run_ssp_in_libcosim(str(path), STOP, STEP, [tuple(r.split(".")) for r in record])


def _t_prev() -> np.ndarray:
    """The Stopper's y as the Probe reads it at each row: t_(k-1), and 0 at t0."""
    t = np.arange(round(STOP / STEP) + 1) * STEP
    return np.concatenate([[0.0], t[:-1]])


def test_a_linear_transformation_applies_as_in_libcosim(tmp_path, c_fmus):
    path = ssp(tmp_path, c_fmus, '<ssc:LinearTransformation factor="0.5" offset="1.0"/>')
    a, b = ours(path), libcosim(path)
    np.testing.assert_allclose(a["p.y"], b["p.y"], rtol=1e-15, atol=0)
    # Probe's a = 0.5, b = 1: y = 0.5 (0.5 y_s + 1) + 1, where the t0 row is propagated.
    expected = 0.5 * (0.5 * np.concatenate([[0.0], _t_prev()[1:]]) + 1.0) + 1.0
    np.testing.assert_allclose(a["p.y"], expected, rtol=0, atol=1e-12)


SSV = ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet {ns} version="1.0" '
       'name="ext"><ssv:Parameters><ssv:Parameter name="{name}"><ssv:Real value="3.0"{unit}/>'
       '</ssv:Parameter></ssv:Parameters>{units}</ssv:ParameterSet>')


def test_a_parameter_set_from_a_source_file_applies_as_in_libcosim(tmp_path, c_fmus):
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="resources/ext.ssv"/>'
               '</ssd:ParameterBindings>')
    path = ssp(tmp_path, c_fmus, bindings=binding, files={
        "resources/ext.ssv": SSV.format(ns=NS, name="a", unit="", units="")})
    a, b = ours(path), libcosim(path)
    np.testing.assert_allclose(a["p.y"], b["p.y"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(a["p.y"], 3.0 * _t_prev() + 1.0, rtol=0, atol=1e-12)


def test_a_parameter_mapping_renames_and_transforms(tmp_path, c_fmus):
    """libcosim 0.10 does not read ssm:ParameterMapping (it sets 'gain', which the Probe
    lacks, and warns): a hand computation. The mapping sets a = 2 * 3 + 0.5 and maps nothing
    else, so b keeps its start value 1."""
    mapping = ('<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
               '<ssm:MappingEntry source="gain" target="a"><ssc:LinearTransformation '
               'factor="2" offset="0.5"/></ssm:MappingEntry></ssm:ParameterMapping>'
               '</ssd:ParameterMapping>')
    binding = (f'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/ext.ssv">'
               f'{mapping}</ssd:ParameterBinding></ssd:ParameterBindings>')
    path = ssp(tmp_path, c_fmus, bindings=binding, files={
        "resources/ext.ssv": SSV.format(ns=NS, name="gain", unit="", units="")})
    np.testing.assert_allclose(ours(path)["p.y"], 6.5 * _t_prev() + 1.0, rtol=0, atol=1e-12)
    assert not np.allclose(libcosim(path)["p.y"], 6.5 * _t_prev() + 1.0)


def test_a_parameter_in_another_unit_is_converted(tmp_path, c_fmus):
    """An ssv:Real in mm bound to a Real in m: 3000 mm is 3 m (libcosim does not convert)."""
    units = ('<ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
             '</ssv:Units>')
    text = SSV.format(ns=NS, name="b", unit=' unit="mm"', units=units).replace('"3.0"',
                                                                               '"3000.0"')
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="resources/ext.ssv"/>'
               '</ssd:ParameterBindings>')
    path = ssp(tmp_path, c_fmus, bindings=binding, probe_fmu_name="probe_m",
               files={"resources/ext.ssv": text})
    np.testing.assert_allclose(ours(path)["p.y"], 0.5 * _t_prev() + 3.0, rtol=0, atol=1e-12)


MM = ('<ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
      '<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit></ssd:Units>')


def test_a_connector_unit_converts_into_the_fmus_own(tmp_path, c_fmus):
    """The Stopper's y has no unit; its connector says mm, the Probe's u is in m: y arrives
    divided by 1000 (libcosim ignores connector units: y arrives as it is)."""
    stopper_mm = STOPPER_PORTS.replace('<ssc:Real/>', '<ssc:Real unit="mm"/>', 1)
    path = ssp(tmp_path, c_fmus, units=MM, probe_fmu_name="probe_m")
    text = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", text.replace(STOPPER_PORTS, stopper_mm))
        z.write(c_fmus["stopper"], "resources/s.fmu")
        z.write(c_fmus["probe_m"], "resources/p.fmu")
    np.testing.assert_allclose(ours(path)["p.y"], 0.5 * _t_prev() / 1000 + 1.0, rtol=1e-15,
                               atol=0)
    np.testing.assert_allclose(libcosim(path)["p.y"], 0.5 * _t_prev() + 1.0, rtol=1e-15)


def test_an_integer_mapping_maps_and_passes_the_rest(tmp_path, c_fmus):
    """p.e_echo -> q.e_in through {1: 2}: a second Probe reads 2 for 1 (libcosim does not
    read mappings, so: the mapping table by hand)."""
    path = ssp(tmp_path, c_fmus)
    system, _, _ = __import__("cosim.ssp", fromlist=["read_ssp"]).read_ssp(path)
    from cosim.transforms import Transform, function

    conn = system.connections[0]
    mapped = type(conn)("p", "e_echo", "p", "e_in", Transform(mapping=((1, 2),)))
    f = function(system, mapped)
    assert (f(1), f(2), f(7)) == (2, 2, 7)


@pytest.mark.parametrize("edit, needles", [
    (lambda s: s.replace('<ssd:Connector name="u" kind="input"><ssc:Real/>',
                         '<ssd:Connector name="u" kind="input"><ssc:Real/><ssd:Annotations>'
                         '<ssc:Annotation type="com.example"><x/></ssc:Annotation>'
                         '</ssd:Annotations>', 1), ["ssd:Connector 'u'", "annotation"]),
    (lambda s: s.replace("</ssd:Elements>", '<ssd:System name="sub"/></ssd:Elements>'),
     ["ssd:System 'sub'", "nested system"]),
    (lambda s: s.replace('<ssc:LinearTransformation factor="0.5"/>',
                         '<ssc:EnumerationMappingTransformation><ssc:MapEntry source="a" '
                         'target="b"/></ssc:EnumerationMappingTransformation>'),
     ["EnumerationMappingTransformation", "enumeration mapping"]),
    (lambda s: s.replace('<ssd:Component name="p"', '<ssd:Component name="p" '
                         'type="application/x-ssp-package"'), ["'p'", "x-ssp-package"]),
    (lambda s: s.replace("<ssd:Elements>", '<ssd:Connectors><ssd:Connector name="q" '
                         'kind="input"/></ssd:Connectors><ssd:Elements>'),
     ["ssd:System 'top'", "connectors of a system"]),
    (lambda s: s.replace('kind="input"><ssc:Real/></ssd:Connector><ssd:Connector name="y"',
                         'kind="output"><ssc:Real/></ssd:Connector><ssd:Connector name="y"', 1),
     ["connector 'u'", "kind 'output'", "p.u is input"]),
    (lambda s: s.replace('name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>'
                         '</ssd:Component><ssd:Component name="p"',
                         'name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>'
                         '</ssd:Component><ssd:Component name="p"'), []),  # unchanged: runs
    (lambda s: s.replace('startElement="s"', 'startElement="s" suppressUnitConversion="true" '
                         'name="x"'), ["ssd:Connection", "attribute 'name'"]),
    (lambda s: s.replace('<ssc:LinearTransformation factor="0.5"/>',
                         '<ssc:LinearTransformation factor="0.5"/>' + DELAY.format(steps=2)),
     ["Connection[0]", "org.lidar-esc.delay", "steps=\"1\"", "['2']"]),
    (lambda s: s.replace("</ssd:Component></ssd:Elements>",
                         DELAY.format(steps=1) + "</ssd:Component></ssd:Elements>"),
     ["ssd:Component 'p' > ssc:Annotation 'org.lidar-esc.delay'", "on ssd:Component",
      "does not apply it"]),
    (lambda s: s.replace('<ssc:LinearTransformation factor="0.5"/>',
                         '<ssc:LinearTransformation factor="0.5"/><ssd:Annotations>'
                         '<ssc:Annotation type="org.lidar-esc.variables"/></ssd:Annotations>'),
     ["ssd:Connection > ssc:Annotation 'org.lidar-esc.variables'", "on ssd:Connection"]),
], ids=["annotation", "nested-system", "enumeration-mapping", "nested-ssp", "system-connector",
        "wrong-kind", "plain", "unknown-attribute", "delay-of-two-steps", "delay-on-a-component",
        "a-map-on-a-connection"])
def test_content_the_master_does_not_apply_is_refused_by_name(tmp_path, c_fmus, edit, needles):
    path = ssp(tmp_path, c_fmus, '<ssc:LinearTransformation factor="0.5"/>')
    text = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    edited = tmp_path / "e.ssp"
    with zipfile.ZipFile(edited, "w") as z:
        z.writestr("SystemStructure.ssd", edit(text))
        z.write(c_fmus["stopper"], "resources/s.fmu")
        z.write(c_fmus["probe"], "resources/p.fmu")
    if not needles:
        assert len(ours(edited)["p.y"]) == 11
        return
    with pytest.raises(ConfigError) as info:
        load_ssp_scenario(edited)
    message = str(info.value)
    assert "e.ssp" in message and all(n in message for n in needles), message


def test_the_export_writes_a_yaml_factor_as_ssps_linear_transformation(tmp_path, c_fmus):
    """A YAML system with 's.y -> p.u': {factor, offset} exported to SSP: the SSD holds an
    ssc:LinearTransformation, and libcosim and our master run it alike."""
    from cosim.ssp import write_ssp
    from cosim.system import load_system

    (tmp_path / "sys.yaml").write_text(
        f"components:\n  s: {{fmu: {c_fmus['stopper']}}}\n  p: {{fmu: {c_fmus['probe']}}}\n"
        "connections:\n  - 's.y -> p.u': {factor: 0.5, offset: 1.0}\n")
    path = write_ssp(load_system(tmp_path / "sys.yaml"), {}, tmp_path / "w.ssp", 0.0, STOP)
    ssd = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    assert '<ssc:LinearTransformation factor="0.5" offset="1.0"' in ssd
    np.testing.assert_allclose(ours(path)["p.y"], libcosim(path)["p.y"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(ours(path)["p.y"], 0.5 * (0.5 * _t_prev() + 1.0) + 1.0,
                               rtol=0, atol=1e-15)


DELAY = ('<ssd:Annotations><ssc:Annotation type="org.lidar-esc.delay"><lidar-delay:Delay '
         'xmlns:lidar-delay="urn:lidar-esc:ssp:delay" steps="{steps}"/></ssc:Annotation>'
         '</ssd:Annotations>')


def test_the_export_writes_a_delay_as_our_annotation_which_libcosim_ignores(tmp_path, c_fmus):
    """A YAML 's.y -> p.u': {delay: 1} exported: the SSD (valid SSP 1.0) holds our annotation
    on the connection, reads back delayed, and libcosim runs it. Our Gauss-Seidel steps s
    first, so the delay alone makes p read s's y of the step before, as libcosim reads it."""
    from cosim.ssp import read_ssp, write_ssp
    from cosim.system import load_system

    (tmp_path / "sys.yaml").write_text(
        f"components:\n  s: {{fmu: {c_fmus['stopper']}}}\n  p: {{fmu: {c_fmus['probe']}}}\n"
        "connections:\n  - 's.y -> p.u': {delay: 1}\n")
    path = write_ssp(load_system(tmp_path / "sys.yaml"), {}, tmp_path / "w.ssp", 0.0, STOP)
    ssd = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    assert 'type="org.lidar-esc.delay"' in ssd and '<lidar-delay:Delay steps="1"' in ssd
    (conn,) = read_ssp(path)[0].connections
    assert (str(conn), conn.delay) == ("s.y -> p.u", 1)
    import dataclasses

    s = dataclasses.replace(load_ssp_scenario(path), record=[("p", "y")])
    gauss_seidel = simulate(s, algorithm="gauss-seidel")["p.y"]
    np.testing.assert_allclose(gauss_seidel, libcosim(path)["p.y"], rtol=1e-15, atol=0)
    # The Probe's a = 0.5, b = 1: y = 0.5 y_s + 1, y_s = t_(k-1) (without the delay: t_k).
    np.testing.assert_allclose(gauss_seidel[1:], 0.5 * _t_prev()[1:] + 1.0, rtol=0, atol=1e-15)


def test_an_unpacked_ssd_takes_its_parameter_file_from_beside_it_and_nothing_outside(
        tmp_path, c_fmus):
    """`run X.ssd`: the SSD's folder is the SSP; a source beside the SSD applies, one that
    leaves the folder is refused by name."""
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="ext.ssv"/>'
               '</ssd:ParameterBindings>')
    archive = ssp(tmp_path, c_fmus, bindings=binding,
                  files={"ext.ssv": SSV.format(ns=NS, name="a", unit="", units="")})
    folder = tmp_path / "unpacked"
    zipfile.ZipFile(archive).extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    np.testing.assert_allclose(ours(ssd)["p.y"], 3.0 * _t_prev() + 1.0, rtol=0, atol=1e-12)
    (tmp_path / "outside.ssv").write_bytes((folder / "ext.ssv").read_bytes())
    ssd.write_text(ssd.read_text().replace('source="ext.ssv"', 'source="../outside.ssv"'))
    with pytest.raises(ConfigError, match="points outside the SSP"):
        load_ssp_scenario(ssd)


OSP_NS = 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'


def test_libcosims_step_annotations_apply_as_in_libcosim(tmp_path, c_fmus):
    """osp:FixedStepAlgorithm (the macro step) and osp:StepSizeHint (the Probe every second
    step), libcosim's own annotations: both engines step alike."""
    import dataclasses

    from cosim.libcosim_run import run_ssp_in_libcosim

    hint = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
            '<osp:StepSizeHint value="0.1"/></ssc:Annotation></ssd:Annotations>')
    path = ssp(tmp_path, c_fmus, bindings=hint)
    text = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    text = text.replace(f"{NS} ", f"{NS} {OSP_NS} ", 1).replace(
        f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/>',
        f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"><ssd:Annotations>'
        '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
        '<osp:FixedStepAlgorithm baseStepSize="0.05"/></osp:Algorithm></ssc:Annotation>'
        '</ssd:Annotations></ssd:DefaultExperiment>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", text)
        z.write(c_fmus["stopper"], "resources/s.fmu")
        z.write(c_fmus["probe"], "resources/p.fmu")
    s = load_ssp_scenario(path)
    assert (s.step, s.steps) == (0.05, {"p": 2})
    mine = simulate(dataclasses.replace(s, record=[("p", "y")]), algorithm="jacobi")
    theirs = run_ssp_in_libcosim(str(path), STOP, 0.05, [("p", "y")])
    # libcosim samples the Probe at its own steps (every 0.1 s); our rows are every 0.05 s.
    np.testing.assert_allclose(mine["p.y"][::2], theirs["p.y"], rtol=1e-15, atol=0)
    assert len(mine["p.y"]) == 21 and all(mine["p.y"][2:20:2] == mine["p.y"][3::2])


# --- inside nested systems (issues 33 and 34 together) ---------------------------------------
NESTED_PROBE = PROBE_PORTS.replace(
    "</ssd:Connectors>", "</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding>"
    '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="own"><ssv:Parameters>'
    '<ssv:Parameter name="a"><ssv:Real value="3.0"/></ssv:Parameter></ssv:Parameters>'
    "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
    '<osp:StepSizeHint value="0.1"/></ssc:Annotation></ssd:Annotations>')


def _binding(name: str, value: str, unit: str = "") -> str:
    units = ('<ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
             '</ssv:Units>') if unit else ""
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="set"><ssv:Parameters><ssv:Parameter '
            f'name="{name}"><ssv:Real value="{value}"{unit}/></ssv:Parameter></ssv:Parameters>'
            f'{units}</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
            '</ssd:ParameterBindings>')


def _nested_ssp(tmp: Path, fmus: dict, edit=lambda text: text) -> Path:
    """s.y -> sub.x; inside the nested system sub: x (in mm) -> p.u (in m) through a factor
    2, p.y -> out. Bindings: p's own a = 3, sub's p.a = 4 over it, the top's sub.p.b = 2000 mm,
    sub's own input connector x = 5 (in mm). ``edit`` changes the SSD's text."""
    bindings = (_binding("p.a", "4.0").replace("</ssd:ParameterBindings>", "")
                + _binding("x", "5.0").replace("<ssd:ParameterBindings>", ""))
    sub = ('<ssd:System name="sub"><ssd:Connectors><ssd:Connector name="x" kind="input">'
           '<ssc:Real unit="mm"/></ssd:Connector><ssd:Connector name="out" kind="output">'
           f'<ssc:Real/></ssd:Connector></ssd:Connectors>{bindings}<ssd:Elements>'
           f'<ssd:Component name="p" source="resources/p.fmu">{NESTED_PROBE}</ssd:Component>'
           '</ssd:Elements><ssd:Connections><ssd:Connection startConnector="x" endElement="p" '
           'endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>'
           '<ssd:Connection startElement="p" startConnector="y" endConnector="out"/>'
           '</ssd:Connections></ssd:System>')
    top = _binding("sub.p.b", "2000.0", unit=' unit="mm"')
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} '
           f'{OSP_NS} version="1.0" name="t"><ssd:System name="top">{top}<ssd:Elements>'
           f'<ssd:Component name="s" source="resources/s.fmu">{STOPPER_PORTS}</ssd:Component>'
           f'{sub}</ssd:Elements><ssd:Connections><ssd:Connection startElement="s" '
           'startConnector="y" endElement="sub" endConnector="x"/></ssd:Connections>'
           f'</ssd:System>{MM}'
           f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/>'
           '</ssd:SystemStructureDescription>')
    path = tmp / "nested.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", edit(ssd))
        z.write(fmus["stopper"], "resources/s.fmu")
        z.write(fmus["probe_m"], "resources/p.fmu")
    return path


def test_a_nested_systems_transformations_units_bindings_and_hints_apply(tmp_path, c_fmus):
    """The nested SSP of ``_nested_ssp``: p.a = 4, p.b = 2 m, p.u starts at 2 * 0.005 m, p
    steps every macro step by its hint. libcosim does not read nested systems: a hand
    computation, p.y = 4 * 2 * y_s / 1000 + 2."""
    path = _nested_ssp(tmp_path, c_fmus)
    import dataclasses

    with pytest.warns(UnitNote, match=r"connection 'x -> p.u': converts mm -> m: x 0.001"):
        s = load_ssp_scenario(path)
    assert s.steps == {"sub.p": 1}
    values = s.initial_values()
    assert (values[("sub.p", "a")], values[("sub.p", "b")]) == (4.0, 2.0)
    assert values[("sub.p", "u")] == pytest.approx(0.01, rel=1e-15)
    got = simulate(dataclasses.replace(s, record=[("sub.p", "y"), ("sub", "out")]),
                   algorithm="jacobi")
    np.testing.assert_allclose(got["sub.p.y"], 8e-3 * _t_prev() + 2.0, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(got["sub.out"], got["sub.p.y"])


def test_a_subsystems_inner_factor_is_exported_inside_its_nested_system_and_runs_back(
        tmp_path, c_fmus):
    """A YAML subsystem whose inner connection has a factor: the export's nested ssd:System
    holds its ssc:LinearTransformation, and the SSP runs as the YAML system does."""
    from cosim.ssp import write_ssp
    from cosim.system import load_system

    (tmp_path / "sub.yaml").write_text(
        f"inputs: {{x: null}}\noutputs: {{out: null}}\ncomponents:\n"
        f"  p: {{fmu: {c_fmus['probe']}}}\nconnections:\n"
        "  - 'x -> p.u': {factor: 2.0, offset: 1.0}\n  - p.y -> out\n")
    (tmp_path / "sys.yaml").write_text(
        f"components:\n  s: {{fmu: {c_fmus['stopper']}}}\n  sub: {{system: sub.yaml}}\n"
        "connections: [s.y -> sub.x]\n")
    (tmp_path / "sc.yaml").write_text("system: sys.yaml\nstop_time: 1.0\nstep: 0.1\n"
                                      "record: [sub.p.y]\n")
    path = write_ssp(load_system(tmp_path / "sys.yaml"), {}, tmp_path / "w.ssp", 0.0, STOP)
    ssd = zipfile.ZipFile(path).read("SystemStructure.ssd").decode()
    nested = ssd[ssd.index('<ssd:System name="sub">'):]
    assert '<ssc:LinearTransformation factor="2.0" offset="1.0"' in nested
    yaml_run = simulate(tmp_path / "sc.yaml", algorithm="jacobi")["sub.p.y"]
    np.testing.assert_array_equal(ours(path, record=("sub.p.y",))["sub.p.y"], yaml_run)
    np.testing.assert_allclose(yaml_run, 0.5 * (2.0 * _t_prev() + 1.0) + 1.0, rtol=0,
                               atol=1e-15)


@pytest.mark.parametrize("edit, needles", [
    (lambda s: s.replace('name="out" kind="output"', 'name="out" kind="parameter"'),
     ["ssd:System 'sub'", "connector 'out' of kind 'parameter'", "input and output"]),
    (lambda s: s.replace('kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors><ssd:Para',
                         'kind="output"><ssc:Integer/></ssd:Connector></ssd:Connectors><ssd:Para'),
     ["ssd:System 'sub'", "connector 'out' is ssc:Integer", "Real"]),
    (lambda s: s.replace('<ssd:Connection startConnector="x"', '<ssd:Connection '
                         'startConnector="z"'), ["ssd:System 'sub'", "Connection[0]",
                                                 "z has no ssd:Connector in the system's"]),
    (lambda s: s.replace('type="com.opensimulationplatform"><osp:StepSizeHint',
                         'type="com.example"><osp:StepSizeHint'),
     ["ssd:System 'sub'", "ssd:Component 'p'", "annotation of a type other"]),
    (lambda s: s.replace('<ssc:Real unit="mm"/></ssd:Connector><ssd:Connector name="out"',
                         '<ssc:Real unit="km"/></ssd:Connector><ssd:Connector name="out"'),
     ["ssd:System 'sub'", "connector 'x'", "unit 'km' is not defined"]),
], ids=["parameter-connector", "connector-type", "undeclared-connector", "foreign-annotation",
        "undefined-unit"])
def test_what_a_nested_system_holds_that_the_master_does_not_apply_is_refused_by_name(
        tmp_path, c_fmus, edit, needles):
    with pytest.raises(ConfigError) as info:
        load_ssp_scenario(_nested_ssp(tmp_path, c_fmus, edit))
    message = str(info.value)
    assert "nested.ssp" in message and all(n in message for n in needles), message
