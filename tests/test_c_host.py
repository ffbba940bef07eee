"""Our FMUs and the container FMU in non-Python hosts: the C hosts of tests/c, with libpython
preloaded as the export README says, and FMPy in a fresh Python process.

pythonfmu's export library frees its Python state twice at exit, which aborted the host until
our FMUs guarded their exit (fmus/lidar_esc_fmi.py). Here every FMU runs in 8 fresh C-host
processes, each of which must exit 0 with every output equal to FMPy's to 1e-12. The defect is
at exit, not in the run, so one run is the 60 s comparison and the other 7 are 1 s long.
valgrind then checks (tests/test_c_host_valgrind.py), whatever the heap's layout, that no
process makes an invalid read or write.
"""

from __future__ import annotations

import pytest

from .c_build import run_in_c_host
from .c_host_common import (
    LONG,
    NAMES,
    SHORT,
    STEP,
    assert_equal,
    binaries,
    binary_for,
    exported_fmus,
    fmpy_references,
    outputs,
)

RUNS = 8  # valgrind checks the mechanism in every layout; these check the exit code


@pytest.fixture(scope="module")
def binary(tmp_path_factory):
    return binaries(tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return exported_fmus(tmp_path_factory.mktemp("exported"))


@pytest.fixture(scope="module")
def references(fmus, tmp_path_factory):
    return fmpy_references(fmus, (LONG, SHORT), tmp_path_factory.mktemp("fmpy"))


@pytest.mark.parametrize("name", NAMES)
def test_fresh_c_host_processes_exit_0_with_fmpys_results(binary, fmus, references, name,
                                                          tmp_path):
    """8 fresh processes (FMI 2.0 or 3.0 host): all exit 0, all give FMPy's results."""
    fmu, outs = fmus[name], outputs(fmus[name])
    codes, last = [], ""
    for run in range(RUNS):
        stop = LONG if run == 0 else SHORT
        proc, table = run_in_c_host(binary_for(binary, name), fmu, {}, outs, stop, STEP,
                                    tmp_path)
        assert_equal(table, references[name, stop], f"run {run}, exit {proc.returncode}")
        codes.append(proc.returncode)
        if proc.returncode:
            last = proc.stderr[-500:]
    assert codes == [0] * RUNS, f"exit codes {codes} (negative: killed by that signal)\n{last}"
