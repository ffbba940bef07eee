"""Our FMUs and the container FMU in non-Python hosts: the C hosts of tests/c, with libpython
preloaded as the export README says, and FMPy in a fresh Python process.

pythonfmu's export library frees its Python state twice at exit, which aborted the host until
our FMUs guarded their exit (fmus/lidar_esc_fmi.py). Here every FMU runs in 20 fresh C-host
processes, each of which must exit 0 with every output equal to FMPy's to 1e-12. The defect is
at exit, not in the run, so one run is the 60 s comparison and the other 19 are 1 s long.
valgrind then checks, whatever the heap's layout, that no process makes an invalid read or
write.
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .c_build import HERE, c_host_args, host, host3, python_env, run_in_c_host
from .fmu_helpers import ours, ours3

RUNS = 20
LONG, SHORT, STEP = 60.0, 1.0, 0.1
FMUS = ["LidarSensor", "EIClassifier", "ModelGuidedESC", "SpeedController", "Carrier"]
NAMES = [*FMUS, "container", *[f"fmi3:{n}" for n in FMUS]]
# One valgrind process per group: it loads, runs and frees each FMU of the group in turn and
# keeps them all loaded, so that every binary's own exit path runs at the process's exit
# (without the guard valgrind finds an invalid access in each of the five binaries).
GROUPS = {"fmi2": FMUS, "fmi3": [f"fmi3:{n}" for n in FMUS], "container": ["container"]}


@pytest.fixture(scope="module")
def binary(tmp_path_factory) -> dict[int, Path]:
    tmp = tmp_path_factory.mktemp("host")
    return {2: host(tmp), 3: host3(tmp)}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """name -> FMU: the five FMI 2.0 and five FMI 3.0 builds, and the exported container."""
    from lidar_esc.cli import main

    out = tmp_path_factory.mktemp("exported")
    assert main(["export", "--out", str(out), "--container"]) == 0
    return {**ours(), "container": out / "lidar_esc_loop.fmu",
            **{f"fmi3:{n}": f for n, f in ours3().items()}}


def _outputs(fmu: Path) -> list[str]:
    from fmpy import read_model_description

    return [v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "output"
            and v.type in ("Real", "Integer", "Boolean", "Float64", "Int32")]


# FMPy in a fresh Python process runs every FMU at both lengths: a Python host, with each
# extraction a binary of its own (22 in one process), must exit 0 too.
FMPY = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
for fmu, stop, step, outputs, path in json.loads(sys.argv[1]):
    r = simulate_fmu(fmu, stop_time=stop, step_size=step, output_interval=step, output=outputs)
    np.savez(path, **{n: np.asarray(r[n], dtype=float) for n in ("time", *outputs)})
"""


@pytest.fixture(scope="module")
def references(fmus, tmp_path_factory) -> dict[tuple[str, float], dict[str, np.ndarray]]:
    """(name, stop) -> FMPy's results."""
    tmp = tmp_path_factory.mktemp("fmpy")
    jobs = {(name, stop): (str(fmus[name]), stop, STEP, _outputs(fmus[name]),
                           str(tmp / f"{name.replace(':', '_')}_{stop:g}.npz"))
            for name in NAMES for stop in (LONG, SHORT)}
    proc = subprocess.run([sys.executable, "-c", FMPY, json.dumps(list(jobs.values()))],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"FMPy's process: exit {proc.returncode}\n{proc.stderr[-800:]}"
    return {key: dict(np.load(job[-1])) for key, job in jobs.items()}


def _read(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _assert_equal(table: Path, reference: dict[str, np.ndarray], what: str) -> None:
    theirs = _read(table)
    assert len(theirs["time"]) == len(reference["time"]), what
    np.testing.assert_allclose(theirs["time"], reference["time"], rtol=0, atol=1e-9,
                               err_msg=what)
    for name in reference:
        if name != "time":
            np.testing.assert_allclose(theirs[name], reference[name], rtol=0, atol=1e-12,
                                       err_msg=f"{what}: {name}")


@pytest.mark.parametrize("name", NAMES)
def test_fresh_c_host_processes_exit_0_with_fmpys_results(binary, fmus, references, name,
                                                          tmp_path):
    """20 fresh processes (FMI 2.0 or 3.0 host): all exit 0, all give FMPy's results."""
    fmu, outputs = fmus[name], _outputs(fmus[name])
    codes, last = [], ""
    for run in range(RUNS):
        stop = LONG if run == 0 else SHORT
        proc, table = run_in_c_host(binary[3 if name.startswith("fmi3:") else 2], fmu, {},
                                    outputs, stop, STEP, tmp_path)
        _assert_equal(table, references[name, stop], f"run {run}, exit {proc.returncode}")
        codes.append(proc.returncode)
        if proc.returncode:
            last = proc.stderr[-500:]
    assert codes == [0] * RUNS, f"exit codes {codes} (negative: killed by that signal)\n{last}"


@pytest.fixture(scope="module")
def valgrind() -> str:
    tool = shutil.which("valgrind")
    if tool is None:  # make test installs it with apt-get where it can
        pytest.skip("valgrind is not installed, and make test could not install it (apt-get "
                    "needs root or sudo)")
    return tool


@pytest.mark.parametrize("group", GROUPS)
def test_no_invalid_read_or_write_under_valgrind(valgrind, binary, fmus, references, group,
                                                 tmp_path):
    """Each FMU's whole life in the C host, its exit included, under valgrind's memcheck.

    --undef-value-errors=no and --leak-check=no keep it fast; reads and writes of freed or
    unallocated memory are still errors. tests/c/valgrind.supp holds one false positive, of
    ld.so's strncmp."""
    log = tmp_path / "valgrind.log"
    cmd = [valgrind, "--undef-value-errors=no", "--leak-check=no", "--error-exitcode=99",
           f"--suppressions={HERE / 'valgrind.supp'}", f"--log-file={log}",
           str(binary[3 if group == "fmi3" else 2])]
    tables = {}
    for name in GROUPS[group]:
        args, tables[name] = c_host_args(fmus[name], {}, _outputs(fmus[name]), SHORT, STEP,
                                         tmp_path)
        cmd += [*(["--"] if len(tables) > 1 else []), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=python_env(), timeout=1800)
    text = log.read_text()
    assert proc.returncode == 0 and "ERROR SUMMARY: 0 errors" in text, (
        f"exit {proc.returncode}\n{text[-3000:]}")
    for name, table in tables.items():
        _assert_equal(table, references[name, SHORT], f"{name} under valgrind")
