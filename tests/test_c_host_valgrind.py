"""Each of our FMUs and the container FMU, its exit included, in the C hosts of tests/c under
valgrind's memcheck: whatever the heap's layout, no process makes an invalid read or write
(tests/test_c_host.py runs them in 8 fresh processes each)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from .c_build import HERE, c_host_args, python_env
from .c_host_common import (
    FMUS,
    SHORT,
    STEP,
    assert_equal,
    binaries,
    exported_fmus,
    fmpy_references,
    outputs,
)

# One valgrind process per group: it loads, runs and frees each FMU of the group in turn and
# keeps them all loaded, so that every binary's own exit path runs at the process's exit
# (without the guard valgrind finds an invalid access in each of the five binaries).
GROUPS = {"fmi2": FMUS, "fmi3": [f"fmi3:{n}" for n in FMUS], "container": ["container"]}


@pytest.fixture(scope="module")
def valgrind() -> str:
    tool = shutil.which("valgrind")
    if tool is None:  # make test installs it with apt-get where it can
        pytest.skip("valgrind is not installed, and make test could not install it (apt-get "
                    "needs root or sudo)")
    return tool


@pytest.fixture(scope="module")
def binary(tmp_path_factory):
    return binaries(tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return exported_fmus(tmp_path_factory.mktemp("exported"))


@pytest.fixture(scope="module")
def references(fmus, tmp_path_factory):
    return fmpy_references(fmus, (SHORT,), tmp_path_factory.mktemp("fmpy"))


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
        args, tables[name] = c_host_args(fmus[name], {}, outputs(fmus[name]), SHORT, STEP,
                                         tmp_path)
        cmd += [*(["--"] if len(tables) > 1 else []), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=python_env(), timeout=1800)
    text = log.read_text()
    assert proc.returncode == 0 and "ERROR SUMMARY: 0 errors" in text, (
        f"exit {proc.returncode}\n{text[-3000:]}")
    for name, table in tables.items():
        assert_equal(table, references[name, SHORT], f"{name} under valgrind")
