"""Compiling the tests' C code: small FMI 2.0 and 3.0 hosts and hand-written C FMUs (Stopper,
Stopper3, Lag, whose result depends on the tolerance, and SpeedControllerC, the speed
controller in C)."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "c"
HEADERS = Path(__import__("fmpy").__file__).parent / "c-code"  # the standard's headers
STOPPER_GUID = "{5709a7f1-0c8d-4bd8-a3f0-7d3e6d2c3b01}"
STOPPER_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Stopper" guid="{STOPPER_GUID}"
  description="Hand-written C FMU of the lidar-esc tests: y = t, echo = 2 u + 1, stops at stop_at"
  generationTool="lidar-esc tests (C)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Stopper" canHandleVariableCommunicationStepSize="true"/>
  <LogCategories>
    <Category name="logStatusWarning"/>
    <Category name="logStatusDiscard"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"
      initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="echo" valueReference="2" causality="output" variability="continuous"
      initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="stop_at" valueReference="3" causality="parameter"
      variability="tunable"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="3" dependencies="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies=""/>
      <Unknown index="3" dependencies="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def compiler() -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the C host and C FMU tests need one")
    return cc


def compile_c(source: str, out: Path, shared: bool = False, flags: tuple[str, ...] = ()) -> Path:
    cmd = [compiler(), "-O1", "-Wall", "-std=c99" if shared else "-std=gnu99", *flags, "-I",
           str(HEADERS), str(HERE / source), "-o", str(out)]
    cmd += ["-shared", "-fPIC", "-lm"] if shared else ["-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


def host(tmp: Path) -> Path:
    return compile_c("fmi2_host.c", tmp / "fmi2_host")


def host3(tmp: Path) -> Path:
    return compile_c("fmi3_host.c", tmp / "fmi3_host")


STOPPER3_TOKEN = "{b8a3e4d2-5c61-4f0e-9a7d-3e2f1c0b9a83}"
STOPPER3_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Stopper3" instantiationToken="{STOPPER3_TOKEN}"
  description="Hand-written C FMI 3.0 FMU of the lidar-esc tests: y = t, echo = 2 u + 1"
  generationTool="lidar-esc tests (C)">
  <CoSimulation modelIdentifier="Stopper3" canHandleVariableCommunicationStepSize="true"/>
  <LogCategories>
    <Category name="logStatusWarning"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous"/>
    <Float64 name="u" valueReference="2" causality="input" variability="continuous" start="0"/>
    <Float64 name="echo" valueReference="3" causality="output" variability="continuous"/>
    <Float64 name="stop_at" valueReference="4" causality="parameter" variability="tunable"
      start="1e300"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="3" dependencies="2"/>
    <InitialUnknown valueReference="1" dependencies=""/>
    <InitialUnknown valueReference="3" dependencies="2"/>
  </ModelStructure>
</fmiModelDescription>
"""


def _stubs(version: int, implemented: str) -> str:
    """C stubs returning 3 (fmi2Error, fmi3Error) for every FMI function of ``version`` the
    FMU does not implement: FMPy binds all of them at load time. The file includes no FMI
    header, so no prototype clashes; a host calling one would get the error status."""
    import re

    declared = re.findall(rf"FMI{version}_Export fmi{version}\w+TYPE\s+(fmi{version}\w+);",
                          (HEADERS / f"fmi{version}Functions.h").read_text())
    have = set(re.findall(rf"FMI{version}_Export [^(]*?\b(fmi{version}\w+)\(", implemented))
    return "".join(f"int {name}(void) {{ return 3; }}\n" for name in declared
                   if name not in have)


def _with_stubs(source: str, so: Path, version: int, flags: tuple[str, ...] = ()) -> Path:
    """``source`` compiled into ``so`` with ``_stubs`` for what it leaves out."""
    stubs = so.with_name(f"{so.stem}_stubs.c")
    stubs.write_text("/* generated by tests/c_build.py */\n"
                     + _stubs(version, (HERE / source).read_text()))
    subprocess.run([compiler(), "-O1", "-Wall", "-std=c99", *flags, "-I", str(HEADERS),
                    "-shared", "-fPIC", str(HERE / source), str(stubs), "-o", str(so), "-lm"],
                   check=True, capture_output=True, text=True)
    return so


def stopper3_fmu(tmp: Path) -> Path:
    so = _with_stubs("stopper_fmu3.c", tmp / "Stopper3.so", 3)
    return _package(tmp / "Stopper3.fmu", STOPPER3_MD, so, "x86_64-linux", "stopper_fmu3.c")


def stopper_fmu(tmp: Path) -> Path:
    so = compile_c("stopper_fmu2.c", tmp / "Stopper.so", shared=True)
    return _package(tmp / "Stopper.fmu", STOPPER_MD, so, "linux64", "stopper_fmu2.c")


PROBE_GUID = "{0d9c4a4e-77a1-4b8e-9c55-1f3f0e5a2b17}"
PROBE_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Probe" guid="{PROBE_GUID}"
  description="Hand-written C FMU of the lidar-esc tests: y = a u + b, z = 2 y, s = ok"
  generationTool="lidar-esc tests (C)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Probe" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <TypeDefinitions>
    <SimpleType name="Level"><Enumeration><Item name="one" value="1"/><Item name="two" value="2"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"
      initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="a" valueReference="2" causality="parameter" variability="tunable">
      <Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="3" causality="parameter" variability="tunable">
      <Real start="1"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="4" causality="parameter" variability="tunable">
      <Integer start="0"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="5" causality="output" variability="discrete"
      initial="exact"><String start="ok"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="6" causality="output" variability="continuous"
      initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="e_in" valueReference="7" causality="input" variability="discrete">
      <Enumeration declaredType="Level" start="1"/></ScalarVariable>
    <ScalarVariable name="e_echo" valueReference="8" causality="output" variability="discrete"
      initial="calculated"><Enumeration declaredType="Level"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="2"/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies="2"/>
      <Unknown index="9" dependencies="8"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies="2"/>
      <Unknown index="7" dependencies="2"/>
      <Unknown index="9" dependencies="8"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def probe_fmu(tmp: Path, evil: bool = False) -> Path:
    """The Probe FMU; ``evil``: its fmi2Instantiate writes the file $PROBE_MARKER names."""
    name = "Evil" if evil else "Probe"
    so = tmp / f"{name}_build" / "Probe.so"
    so.parent.mkdir(parents=True, exist_ok=True)
    cmd = [compiler(), "-O1", "-Wall", "-std=c99", "-I", str(HEADERS), "-shared", "-fPIC",
           *(["-DPROBE_EVIL"] if evil else []), str(HERE / "probe_fmu2.c"), "-o", str(so)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _package(tmp / f"{name}.fmu", PROBE_MD, so, "linux64", "probe_fmu2.c")


PROBE3_TOKEN = "{4e1f7c2a-93b5-4d7e-8a61-5c0b2f9d3e48}"
PROBE3_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Probe3" instantiationToken="{PROBE3_TOKEN}"
  description="Hand-written C FMI 3.0 FMU of the lidar-esc tests: Int64 Enumerations, Float32,
  Strings" generationTool="lidar-esc tests (C)">
  <CoSimulation modelIdentifier="Probe3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <TypeDefinitions>
    <EnumerationType name="Big">
      <Item name="one" value="1"/>
      <Item name="two" value="2"/>
      <Item name="big" value="1099511627781"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Enumeration name="e_param" valueReference="1" declaredType="Big" causality="parameter"
      variability="tunable" start="1099511627781"/>
    <Enumeration name="e_out" valueReference="2" declaredType="Big" causality="output"
      variability="discrete"/>
    <Enumeration name="e_in" valueReference="3" declaredType="Big" causality="input"
      variability="discrete" start="1"/>
    <Enumeration name="e_echo" valueReference="4" declaredType="Big" causality="output"
      variability="discrete"/>
    <Float32 name="f" valueReference="5" causality="parameter" variability="tunable" start="1"/>
    <Float32 name="f_out" valueReference="6" causality="output" variability="continuous"/>
    <String name="label" valueReference="7" causality="parameter" variability="tunable">
      <Start value="ok"/></String>
    <String name="s" valueReference="8" causality="output" variability="discrete"/>
    <Float64 name="x" valueReference="9" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="4" dependencies="3"/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="8" dependencies=""/>
    <Output valueReference="9" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="4" dependencies="3"/>
    <InitialUnknown valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="8" dependencies=""/>
    <InitialUnknown valueReference="9" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"""


def probe3_fmu(tmp: Path) -> Path:
    so = _with_stubs("probe_fmu3.c", tmp / "Probe3.so", 3)
    return _package(tmp / "Probe3.fmu", PROBE3_MD, so, "x86_64-linux", "probe_fmu3.c")


LAG_GUID = "{0b7e2c4a-91d3-4f6e-8a25-6c1f3d9e7b42}"
LAG_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Lag" guid="{LAG_GUID}"
  description="Hand-written C FMU of the lidar-esc tests: x' = k (u - x) while enable, by an
  adaptive Heun-Euler pair at the relative tolerance of fmi2SetupExperiment"
  generationTool="lidar-esc tests (C)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Lag" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="4" stepSize="0.125" tolerance="1e-3"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous"
      initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="1" causality="output" variability="discrete"
      initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="enable" valueReference="3" causality="input" variability="discrete">
      <Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="4" causality="parameter" variability="tunable">
      <Real start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def lag_fmu(tmp: Path) -> Path:
    so = _with_stubs("lag_fmu2.c", tmp / "Lag.so", 2)
    return _package(tmp / "Lag.fmu", LAG_MD, so, "linux64", "lag_fmu2.c")


def _block_md(name: str, guid: str, variables: list[tuple[str, str, str]],
              dependencies: dict[int, str]) -> str:
    """A foreign tool's kind of model description: Reals without units or descriptions."""
    body = ""
    for vr, (var, causality, start) in enumerate(variables):
        variability = "fixed" if causality == "parameter" else "continuous"
        initial = ' initial="calculated"' if causality == "output" else ""
        attr = f' start="{start}"' if start else ""
        body += (f'    <ScalarVariable name="{var}" valueReference="{vr}" causality="{causality}" '
                 f'variability="{variability}"{initial}><Real{attr}/></ScalarVariable>\n')
    unknowns = "".join(f'      <Unknown index="{i}" dependencies="{d}"/>\n'
                       for i, d in dependencies.items())
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}"
  generationTool="lidar-esc tests (C), named as other tools name their blocks"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
{body}  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}    </Outputs>
    <InitialUnknowns>
{unknowns}    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


# name -> (BLOCK, variables (name, causality, start), output index -> its dependencies)
BLOCKS = {
    "Feedback": (1, [("u1", "input", "0"), ("u2", "input", "0"), ("y", "output", "")],
                 {3: "1 2"}),
    "PID": (2, [("u", "input", "0"), ("y", "output", ""), ("pid.k", "parameter", "1"),
                ("pid.Ti", "parameter", "10")], {2: "1"}),
    "Integrator": (3, [("In1", "input", "0"), ("Out1", "output", ""),
                       ("Integrator.InitialCondition", "parameter", "0")], {2: ""}),
}


def block_fmu(tmp: Path, name: str) -> Path:
    """Feedback.fmu, PID.fmu or Integrator.fmu: tests/c/blocks_fmu2.c as that block, with
    the names and the bare model description of another tool's export."""
    block, variables, dependencies = BLOCKS[name]
    so = tmp / f"{name}_build" / f"{name}.so"
    so.parent.mkdir(parents=True, exist_ok=True)
    _with_stubs("blocks_fmu2.c", so, 2, (f"-DBLOCK={block}",))
    guid = f"{{4f1c6a2e-0b7d-4e59-9a3c-5d2e8f1b7c0{block}}}"
    return _package(tmp / f"{name}.fmu", _block_md(name, guid, variables, dependencies), so,
                    "linux64", "blocks_fmu2.c")


SPEED_CONTROLLER_GUID = "{3f6b2a1e-8c4d-4e7a-9b15-0d2c6e8f4a71}"


def _variable(name: str, vr: int, causality: str, variability: str, description: str,
              element: str) -> str:
    initial = ' initial="exact"' if causality == "output" else ""
    return (f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
            f'variability="{variability}"{initial}\n      description="{description}">\n'
            f"      {element}</ScalarVariable>\n")


_QUANTITY = {"m": "Length", "m/s": "Velocity", "rad": "Angle", "rad/s": "AngularVelocity"}


def _real(name: str, vr: int, causality: str, unit: str, description: str, extra: str = "",
          variability: str = "continuous") -> str:
    return _variable(name, vr, causality, variability, description,
                     f'<Real quantity="{_QUANTITY[unit]}" unit="{unit}"{extra} start="0"/>')


# The variables, value references, causalities, variabilities and start values of
# fmus/lidar_esc_pid.py, with the units, ranges and descriptions of the pid slot.
_SC_VARIABLES = "".join([
    _real("R", 0, "input", "m", "measured range to the target, the mean of the scan's valid "
          "returns", ' min="0"'),
    _real("R_ref", 1, "input", "m", "range reference, from the ESC or the look-up table"),
    _real("v_protect", 2, "input", "m/s", "x velocity that protection asks for, + toward the "
          "target (v_x in mode 2)"),
    _real("heading", 3, "input", "rad", "carrier heading; the heading hold steers it to 0"),
    _variable("mode", 4, "input", "discrete", "who sets R_ref: 0 look-up, 1 ESC, 2 protection "
              "(then v_x = v_protect); others are an error",
              '<Integer min="0" max="2" start="0"/>'),
    _variable("hold_lateral", 5, "input", "discrete", "true: no lateral motion (v_y = 0); false: "
              "v_y = lateral_speed (Experiment II)", '<Boolean start="true"/>'),
    _variable("controller", 6, "parameter", "tunable", "thesis-deployed | thesis-esc-only | pid "
              "(a change re-initializes; others are refused)", '<String start="thesis-deployed"/>'),
    _real("lateral_speed", 7, "parameter", "m/s", "y speed while hold_lateral is false "
          "(Experiment II)", variability="tunable"),
    # No min/max on v_x and v_y: the deployed laws' last tiers (0.1 u, 0.2 u) are unbounded,
    # protection passes v_protect on, v_y is lateral_speed; the carrier limits its own speed.
    _real("v_x", 8, "output", "m/s", "x velocity command, + toward the target; unbounded: the "
          "thesis laws scale the range error and protection passes v_protect on (the PID law "
          "saturates at 1.2 m/s)"),
    _real("v_y", 9, "output", "m/s", "y velocity command: lateral_speed or 0"),
    _real("w_z", 10, "output", "rad/s", "angular velocity command, the heading hold "
          "-sin(heading / 2)", ' min="-1" max="1"'),
])
SPEED_CONTROLLER_MD = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="SpeedControllerC" guid="{SPEED_CONTROLLER_GUID}"
  description="The lidar-esc speed controller (the pid slot) in C, as fmus/lidar_esc_pid.py"
  generationTool="lidar-esc tests (C)" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="SpeedControllerC" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="true" canBeInstantiatedOnlyOncePerProcess="false">
    <SourceFiles><File name="speed_controller_fmu2.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="why a call returned fmi2Error (always on)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
{_SC_VARIABLES}  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def speed_controller_fmu(tmp: Path) -> Path:
    """SpeedControllerC.fmu: the speed controller of fmus/lidar_esc_pid.py in C. Contraction
    into fused multiply-adds is off, so its arithmetic rounds as Python's does."""
    so = compile_c("speed_controller_fmu2.c", tmp / "SpeedControllerC.so", shared=True,
                   flags=("-ffp-contract=off",))
    return _package(tmp / "SpeedControllerC.fmu", SPEED_CONTROLLER_MD, so, "linux64",
                    "speed_controller_fmu2.c")


def _package(fmu: Path, model_description: str, so: Path, platform: str, source: str) -> Path:
    """An FMU archive: the model description, the binary for ``platform``, the C source."""
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", model_description)
        z.write(so, f"binaries/{platform}/{so.name}")
        z.write(HERE / source, f"sources/{source}")
    return fmu


_KIND = {"Real": "r", "Integer": "i", "Enumeration": "i", "Boolean": "b", "String": "s",
         "Float64": "r", "Int32": "i"}


def python_env() -> dict[str, str]:
    """What a non-Python host needs for our FMUs (the export README): libpython preloaded and
    the environment's packages on the path."""
    import os
    import site
    import sysconfig

    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    return {**os.environ, "LD_PRELOAD": str(lib), "PYTHONPATH": site.getsitepackages()[0]}


def c_host_args(fmu: Path, start: dict, outputs: list[str], stop: float, step: float,
                tmp: Path) -> tuple[list[str], Path]:
    """The C hosts' argument list for ``fmu`` (unzipped into ``tmp`` once) and its CSV."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    unzipped = tmp / f"{fmu.stem}_unzipped"
    if not unzipped.exists():
        zipfile.ZipFile(fmu).extractall(unzipped)
    args = []
    for name, value in start.items():
        v = variables[name]
        text = str(int(value)) if v.type == "Boolean" else str(value)
        args.append(f"{_KIND[v.type]}:{v.valueReference}={text}")
    args += [f"out:{_KIND[variables[n].type]}:{variables[n].valueReference}:{n}"
             for n in outputs]
    csv_path = tmp / f"{fmu.stem}_c.csv"
    return [str(unzipped), md.coSimulation.modelIdentifier, md.guid, repr(stop), repr(step),
            str(csv_path), *args], csv_path


def run_in_c_host(binary: Path, fmu: Path, start: dict, outputs: list[str], stop: float,
                  step: float, tmp: Path) -> tuple[subprocess.CompletedProcess, Path]:
    """Run ``fmu`` in the C host (a fresh process); returns the process and its CSV."""
    args, csv_path = c_host_args(fmu, start, outputs, stop, step, tmp)
    proc = subprocess.run([str(binary), *args], capture_output=True, text=True,
                          env=python_env(), timeout=300)
    return proc, csv_path
