"""What tests/test_c_host.py and tests/test_c_host_valgrind.py share: the FMUs they run in
the C hosts of tests/c, FMPy's results for them, and the comparison to 1e-12.

Two modules, not one, so that pytest-xdist (``--dist loadfile``) can run the fresh-process
runs and the valgrind runs on its two workers at the same time.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from .c_build import host, host3
from .fmu_helpers import ours, ours3

LONG, SHORT, STEP = 60.0, 1.0, 0.1
FMUS = ["LidarSensor", "EIClassifier", "ModelGuidedESC", "SpeedController", "Carrier"]
NAMES = [*FMUS, "container", *[f"fmi3:{n}" for n in FMUS]]


def binaries(tmp: Path) -> dict[int, Path]:
    """FMI version -> the C host compiled into ``tmp``."""
    return {2: host(tmp), 3: host3(tmp)}


def binary_for(binary: dict[int, Path], name: str) -> Path:
    return binary[3 if name.startswith("fmi3:") else 2]


def exported_fmus(out: Path) -> dict[str, Path]:
    """name -> FMU: the five FMI 2.0 and five FMI 3.0 builds, and the container exported
    into ``out``."""
    from lidar_esc.cli import main

    assert main(["export", "--out", str(out), "--container"]) == 0
    return {**ours(), "container": out / "lidar_esc_loop.fmu",
            **{f"fmi3:{n}": f for n, f in ours3().items()}}


def outputs(fmu: Path) -> list[str]:
    from fmpy import read_model_description

    return [v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "output"
            and v.type in ("Real", "Integer", "Boolean", "Float64", "Int32")]


# FMPy in a fresh Python process runs every FMU at each length asked: a Python host, with
# each extraction a binary of its own (22 in one process at both lengths), must exit 0 too.
FMPY = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
for fmu, stop, step, outputs, path in json.loads(sys.argv[1]):
    r = simulate_fmu(fmu, stop_time=stop, step_size=step, output_interval=step, output=outputs)
    np.savez(path, **{n: np.asarray(r[n], dtype=float) for n in ("time", *outputs)})
"""


def fmpy_references(fmus: dict[str, Path], stops, tmp: Path
                    ) -> dict[tuple[str, float], dict[str, np.ndarray]]:
    """(name, stop) -> FMPy's results, for every name of NAMES and every stop time."""
    jobs = {(name, stop): (str(fmus[name]), stop, STEP, outputs(fmus[name]),
                           str(tmp / f"{name.replace(':', '_')}_{stop:g}.npz"))
            for name in NAMES for stop in stops}
    proc = subprocess.run([sys.executable, "-c", FMPY, json.dumps(list(jobs.values()))],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"FMPy's process: exit {proc.returncode}\n{proc.stderr[-800:]}"
    return {key: dict(np.load(job[-1])) for key, job in jobs.items()}


def _read(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def assert_equal(table: Path, reference: dict[str, np.ndarray], what: str) -> None:
    theirs = _read(table)
    assert len(theirs["time"]) == len(reference["time"]), what
    np.testing.assert_allclose(theirs["time"], reference["time"], rtol=0, atol=1e-9,
                               err_msg=what)
    for name in reference:
        if name != "time":
            np.testing.assert_allclose(theirs[name], reference[name], rtol=0, atol=1e-12,
                                       err_msg=f"{what}: {name}")
