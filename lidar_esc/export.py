"""``lidar-esc export``: the FMUs, an SSP of the whole system, and a single container FMU."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import uuid
from pathlib import Path

from cosim.errors import ConfigError
from cosim.scenario import Scenario, load_scenario
from cosim.ssp import write_ssp
from cosim.tempdirs import TempDir

README = """# lidar-esc export

This folder holds the five FMUs of the lidar-esc loop, `lidar_esc.ssp` (an SSP 1.0 archive of
the system: components, connections and the parameter values of `{scenario}`, with the FMUs
under `resources/`){container_line}.

## What a host needs

The FMUs are pythonfmu FMUs: their binaries run Python through CPython's C API, and at run
time they import only numpy (`{requirement}`, also in each FMU's `resources/requirements.txt`).
So a host needs Python 3.10+ with numpy importable and, if the host is not itself a Python
process, libpython preloaded ("A tool outside Python" below). Nothing else.

The binaries of pythonfmu 0.6.4 to 0.7.0 and pythonfmu3 0.3.4 reset their Python state twice
at process exit (a static shared pointer's destructor frees it, then the library's ELF
destructor resets it again, inside the freed memory), which can abort the host with SIGABRT
after every result is written. Each of these FMUs therefore registers, when instantiated,
its own binary's `finalizePythonInterpreter` as an exit handler: it runs before the two, and
they find nothing left to free (glibc only; elsewhere the FMUs leave exit as it is).

## libcosim (Open Simulation Platform)

```python
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.WARNING)  # libcosim logs every step at its default level
ex = CosimExecution.from_ssp_file(ssp_path="lidar_esc.ssp", step_size=100_000_000)  # 0.1 s in ns
ex.simulate_until(target_time=120_000_000_000)
```

## FMPy

```python
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssv
values = read_ssv("lidar_esc.ssp", "resources/fmpy_parameters.ssv")
result = simulate_ssp("lidar_esc.ssp", stop_time=120.0, step_size=0.1, parameter_set=values)
```
{fmpy_note}
## Our master

```sh
lidar-esc run lidar_esc.ssp --stop-time 120
```

## A tool outside Python (C++, JVM, ...)

The FMU binaries call CPython's C API but do not link libpython (`nm -D` lists the Py*
symbols as undefined, `ldd` shows no libpython): the host must provide them. Start it with
libpython preloaded, from the Python environment whose packages the FMUs import:

```sh
PYLIB=$(python3 -c "import sysconfig as s; print(s.get_config_var('LIBDIR') + '/' + \\
        s.get_config_var('LDLIBRARY'))")
SITE=$(python3 -c "import site; print(site.getsitepackages()[0])")
LD_PRELOAD=$PYLIB PYTHONPATH=$SITE cosim run lidar_esc.ssp
```

(`cosim` is libcosim's command-line tool; any FMI host works the same way.)
"""

FMPY_NOTE = """
FMPy 0.3.32's SSP runner reads and validates the archive, but it ignores the SSD's
`ParameterBindings` (the standard's place for parameter values, which libcosim applies) and
sets only an explicitly passed parameter set, with Real, Integer and Boolean values only
(a String value raises). `resources/fmpy_parameters.ssv` is that parameter set: the numeric
bindings, named `instance.variable`. String presets (`esc.method`, ...) therefore keep the
FMUs' defaults under FMPy's runner. It reads a connection's `ssc:LinearTransformation` but
does not apply it (its runner copies values as they are), and it converts no units.
"""

CONTAINER_OUTPUTS = ("sensor.R", "sensor.PN", "sensor.I", "esc.R_ref", "esc.J", "esc.mode",
                     "ei.EI", "carrier.x", "carrier.y")


def build_container(scenario: Scenario, path: Path, outputs=CONTAINER_OUTPUTS) -> Path:
    """The closed loop as one co-simulation FMU, with FMPy's container FMU support.

    Its parameters are the scenario's numeric bindings (container parameters named
    'instance.variable'); string presets keep the scenario's values through the FMUs'
    defaults, so the scenario must not change them.
    """
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
    )

    system = scenario.system
    _check_plain_connections(system)
    comps = {n: Component(n, Path(c.fmu), c.model) for n, c in system.components.items()}
    var = {n: {v.name: v for v in c.model.modelVariables} for n, c in system.components.items()}
    variables, mappings, outs = [], {}, []
    for (comp, name), value in scenario.initial_values().items():
        v = var[comp][name]
        if v.type not in ("Real", "Integer", "Boolean"):
            if value != v.start:
                raise ValueError(f"container FMUs cannot set String {comp}.{name}={value!r}")
            continue
        cv = ModelVariable(name=f"{comp}.{name}", type=v.type, causality="parameter",
                           variability="fixed", initial="exact", start=str(value))
        _describe(cv, comp, v)
        variables.append(cv)
        mappings[cv] = [(comps[comp], v)]
    for ref in outputs:
        comp, name = ref.split(".", 1)
        v = var[comp][name]
        # An output calculated at initialization (the carrier's pose) stays calculated.
        cv = ModelVariable(name=ref, type=v.type, causality="output", variability=v.variability,
                           initial=v.initial or "exact", start=v.start)
        _describe(cv, comp, v)
        variables.append(cv)
        mappings[cv] = [(comps[comp], v)]
        outs.append(cv)
    md = ModelDescription(
        fmiVersion="2.0", modelName="lidar_esc_loop", instantiationToken=f"{{{uuid.uuid4()}}}",
        description="The lidar-esc closed loop (five FMUs) as one container FMU",
        generationTool="lidar-esc with FMPy container_fmu", variableNamingConvention="structured",
        # It runs Python (the inner pythonfmu FMUs) and numpy: an execution tool, as theirs.
        coSimulation=CoSimulation(modelIdentifier="container_fmu", needsExecutionTool=True,
                                  fixedInternalStepSize=scenario.step,
                                  canHandleVariableCommunicationStepSize=True),
        defaultExperiment=DefaultExperiment(startTime=str(scenario.start_time),
                                            stopTime=str(scenario.stop_time),
                                            stepSize=str(scenario.step)),
        modelVariables=variables, unitDefinitions=_units(system, variables))
    _structure(md, variables, outs, mappings)
    connections = [Connection(comps[c.src], [var[c.src][c.src_var]], comps[c.dst],
                              [var[c.dst][c.dst_var]]) for c in system.connections]
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=[comps[n] for n in system.components],
                           connections=connections, variableMappings=mappings)
    with tempfile.TemporaryDirectory() as tmp:
        create_container_fmu(config, Path(tmp), path)
    _fix_fmpy_container(path, [Path(c.fmu) for c in system.components.values()])
    return path


def _check_plain_connections(system) -> None:
    """FMPy's container copies values as they are: it has no unit conversion or factor."""
    from cosim.transforms import function

    for c in system.connections:
        if function(system, c) is not None:
            raise ConfigError(f"{system.path}: connection '{c}' converts or transforms its "
                              "value, which FMPy's container FMU cannot; export the SSP "
                              "alone (leave out --container)")


def _describe(cv, comp: str, v) -> None:
    """The container variable takes the inner one's unit, display unit and description."""
    from cosim.units import unit_of

    cv.unit, cv.displayUnit = unit_of(v), getattr(v, "displayUnit", None)
    cv.description = f"{comp}: {v.description}" if v.description else comp


def _units(system, variables) -> list:
    """The inner FMUs' definitions of the units the container's variables use."""
    used = {v.unit for v in variables if v.unit}
    found = {}
    for c in system.components.values():
        for unit in c.model.unitDefinitions or []:
            if unit.name in used:
                found.setdefault(unit.name, unit)
    return [found[name] for name in sorted(found)]


def _structure(md, variables, outs, mappings) -> None:
    """Outputs without feedthrough (the container has no inputs); a calculated one an
    InitialUnknown depending on the container parameters its inner one depends on."""
    from fmpy.model_description import Unknown

    md.outputs = [Unknown(index=variables.index(v) + 1, variable=v, dependencies=[])
                  for v in outs]
    exposed = {(comp.name, inner.name): cv for cv, [(comp, inner)] in mappings.items()
               if cv.causality == "parameter"}
    md.initialUnknowns = []
    for v in outs:
        if v.initial != "calculated":
            continue
        comp, inner = mappings[v][0]
        deps = next((u.dependencies for u in comp.modelDescription.initialUnknowns
                     if u.variable is inner), None) or []
        md.initialUnknowns.append(Unknown(index=variables.index(v) + 1, variable=v,
                                          dependencies=[exposed[(comp.name, d.name)]
                                                        for d in deps
                                                        if (comp.name, d.name) in exposed]))


def _platforms(fmu: Path) -> set[str]:
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        return {n.split("/")[1] for n in z.namelist()
                if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]}


def _fix_fmpy_container(path: Path, inner: list[Path]) -> None:
    """Work around five FMPy 0.3.32 container-FMU defects for FMI 2 components.

    * It packs a stray, empty ``Container.zip`` (not part of an FMU): dropped.
    * It ships container binaries for every platform FMPy has, also those no inner FMU has
      (darwin64 here): only the platforms of all inner FMUs are kept.

    * container.json: variable types are mapped to the container's names (Real -> Float64)
      but connection types are written unmapped, and the binary refuses 'Real'.
    * modelDescription.xml: value references are numbered from 0, while the container binary
      reads reference v as its variable v - 1 (reference 0 is invalid).
    * Its binary answers fmi2SetDebugLogging with fmi2Error (``lidar_esc.container_binary``).
    """
    import json
    import re
    import zipfile

    from lidar_esc.container_binary import answer_debug_logging

    names = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32"}
    platforms = set.intersection(*(_platforms(f) for f in inner))
    with zipfile.ZipFile(path) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()
                   if i.filename != "Container.zip" and not (
                       i.filename.startswith("binaries/") and i.filename.count("/") >= 2
                       and i.filename.split("/")[1] not in platforms)}
    config = json.loads(entries["resources/container.json"])
    for c in config["connections"]:
        c["variableType"] = names.get(c["variableType"], c["variableType"])
    entries["resources/container.json"] = json.dumps(config, indent=4).encode()
    xml = entries["modelDescription.xml"].decode()
    xml = re.sub(r'valueReference="(\d+)"', lambda m: f'valueReference="{int(m[1]) + 1}"', xml)
    entries["modelDescription.xml"] = xml.encode()
    for name in entries:  # fmi2SetDebugLogging answers fmi2OK (lidar_esc.container_binary)
        if name.startswith("binaries/") and name.rsplit("/", 1)[-1].startswith("container_fmu"):
            entries[name] = answer_debug_logging(entries[name])
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)


MARKER = "export.json"


def export(scenario_path: str | Path, out: str | Path, container: bool = False,
           fmi_version: int = 2, overwrite: bool = False) -> dict:
    """The scenario's FMUs, an SSP of its system and (``container``) the loop as one FMU. With
    ``fmi_version`` 3 our components are their FMI 3.0 builds (pythonfmu3) in the FMUs and the
    SSP alike; foreign components stay as they are.

    ``out`` must be new, empty, or an earlier export (``export.json`` lists its files), which
    ``overwrite`` replaces. Everything is built in a private temporary folder first and then
    written into ``out`` file by file (never through a link); an export that fails or is
    interrupted removes what it wrote."""
    from cosim import outdir
    from fmus.build import build_fmus

    out = Path(out)
    outdir.check_path(out)
    outdir.refuse_if_held_above(out)
    if fmi_version == 3 and container:
        raise ConfigError("--container builds FMPy's FMI 2.0 container FMU; leave it out with "
                          "--fmi-version 3")
    build = Path(__file__).resolve().parents[1] / "build"
    build_fmus(build / "fmus")
    scenario = load_scenario(scenario_path, import_python=False)  # an export runs no code
    _refuse_in_process(scenario)
    if fmi_version == 3:
        _use_fmi3_builds(scenario, build_fmus(build / "fmus3", fmi_version=3),
                         {f.resolve() for f in build_fmus(build / "fmus").values()})
    created = not out.exists()
    try:
        with outdir.OutDir(out).lock() as claimed:
            _claim(claimed.folder, overwrite)
            return _publish(claimed.folder, *_build(scenario, scenario_path, container))
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()  # only if empty: it was ours, and it holds nothing now
        raise


def _refuse_in_process(scenario: Scenario) -> None:
    """An export holds FMUs: a python: component (located, never imported) is refused."""
    for comp in scenario.system.components.values():
        if not comp.kind.exportable:
            raise ConfigError(f"{scenario.system.path}: components.{comp.name} runs in-process "
                              f"({comp.label}); an export holds FMUs: build it into one first "
                              "(lidar-esc build-fmus)")


def _claim(folder, overwrite: bool) -> None:
    """A new or empty folder, or an earlier export's (replaced only with ``overwrite``)."""
    from cosim import outdir

    folder.refuse_links()
    doc = outdir.marked(folder, MARKER, "export")
    if doc is None:
        return
    files = outdir.listed(doc, [n for n in folder.names() if n != MARKER])
    if not overwrite:
        raise ConfigError(f"out={folder.path}: holds an earlier export ({', '.join(files)}); "
                          "pass overwrite=True to replace it, or choose another out")
    for name in [*files, MARKER]:
        if folder.is_file(name):
            folder.remove(name)


def _build(scenario: Scenario, scenario_path, container: bool) -> tuple[TempDir, dict]:
    """Every file of the export, in a private temporary folder; and each component's FMU
    file name there."""
    from cosim.ssp import fmu_members
    from fmus.build import _runtime_requirement

    staging = TempDir("export")
    try:
        root = staging.path / "export"  # beside the folder's own .owner file
        root.mkdir()
        members = fmu_members(scenario.system)
        for comp in scenario.system.components.values():
            if not (root / members[comp.name]).exists():
                shutil.copy2(comp.fmu, root / members[comp.name])
        write_ssp(scenario.system, scenario.initial_values(), root / "lidar_esc.ssp",
                  scenario.start_time, scenario.stop_time)
        line = ""
        if container:
            build_container(scenario, root / "lidar_esc_loop.fmu")
            line = ", and `lidar_esc_loop.fmu`, the whole loop as one container FMU"
        (root / "README.md").write_text(README.format(
            scenario=Path(scenario_path).name, container_line=line, fmpy_note=FMPY_NOTE,
            requirement=_runtime_requirement()))
        return staging, members
    except BaseException:
        staging.cleanup()
        raise


def _publish(folder, staging: TempDir, members: dict[str, str]) -> dict:
    """Copy the built files into the export folder (new files only), then export.json."""
    import json

    written, names = {}, []
    try:
        built = staging.path / "export"
        for name in sorted(p.name for p in built.iterdir() if p.is_file()):
            with (built / name).open("rb") as src, folder.create(name, binary=True) as dst:
                shutil.copyfileobj(src, dst)
            names.append(name)
        folder.write_atomic(MARKER, json.dumps({"lidar_esc": "export", "files": names},
                                               indent=1) + "\n", replace=False)
    except BaseException:
        for name in names:
            folder.remove(name)
        raise
    finally:
        staging.cleanup()
    for comp, name in members.items():
        written[comp] = folder.path / name
    written["ssp"] = folder.path / "lidar_esc.ssp"
    if "lidar_esc_loop.fmu" in names:
        written["container"] = folder.path / "lidar_esc_loop.fmu"
    return written


def _use_fmi3_builds(scenario: Scenario, fmi3: dict[str, Path], ours: set[Path]) -> None:
    """Swap each of our FMI 2.0 components for its FMI 3.0 build (same variables)."""
    from cosim.fmufile import read_fmu
    from cosim.varmap import apply_map

    for comp in scenario.system.components.values():
        if comp.kind.exportable and Path(comp.fmu).resolve() in ours:
            comp.fmu = fmi3[Path(comp.fmu).stem]
            where = f"{scenario.path}: components.{comp.name}"
            comp.model = apply_map(read_fmu(comp.fmu, where), comp.variables, where, comp.label)
