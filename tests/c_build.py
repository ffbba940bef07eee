"""Compiling the tests' C code: a small FMI 2.0 host and a hand-written C FMU (Stopper)."""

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


def compile_c(source: str, out: Path, shared: bool = False) -> Path:
    cmd = [compiler(), "-O1", "-Wall", "-std=c99" if shared else "-std=gnu99", "-I", str(HEADERS),
           str(HERE / source), "-o", str(out)]
    cmd += ["-shared", "-fPIC"] if shared else ["-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


def host(tmp: Path) -> Path:
    return compile_c("fmi2_host.c", tmp / "fmi2_host")


def stopper_fmu(tmp: Path) -> Path:
    so = compile_c("stopper_fmu2.c", tmp / "Stopper.so", shared=True)
    fmu = tmp / "Stopper.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", STOPPER_MD)
        z.write(so, "binaries/linux64/Stopper.so")
        z.write(HERE / "stopper_fmu2.c", "sources/stopper_fmu2.c")
    return fmu


_KIND = {"Real": "r", "Integer": "i", "Enumeration": "i", "Boolean": "b", "String": "s"}


def python_env() -> dict[str, str]:
    """What a non-Python host needs for our FMUs (the export README): libpython preloaded and
    the environment's packages on the path."""
    import os
    import site
    import sysconfig

    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    return {**os.environ, "LD_PRELOAD": str(lib), "PYTHONPATH": site.getsitepackages()[0]}


def run_in_c_host(binary: Path, fmu: Path, start: dict, outputs: list[str], stop: float,
                  step: float, tmp: Path) -> tuple[subprocess.CompletedProcess, Path]:
    """Run ``fmu`` in the C host (a fresh process); returns the process and its CSV."""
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
    proc = subprocess.run([str(binary), str(unzipped), md.coSimulation.modelIdentifier, md.guid,
                           repr(stop), repr(step), str(csv_path), *args],
                          capture_output=True, text=True, env=python_env(), timeout=300)
    return proc, csv_path
