"""A run starts fast: a plain run loads no plotting, sweep, web or design-time library, a plot
is drawn without pyplot, and versions are read by name (``cosim.run.DISTRIBUTIONS``)."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

from cosim.run import DISTRIBUTIONS, versions

from .fmu_helpers import REPO, ours

# Each costs start-up time and none is needed to run a scenario without its plot.
NOT_FOR_A_PLAIN_RUN = ("matplotlib", "dask", "distributed", "aiohttp", "scipy", "sklearn",
                       "control", "playwright")

_RUNS = """
import json, sys
from lidar_esc.cli import main
loaded = lambda: sorted({m.split('.')[0] for m in sys.modules} & set(sys.argv[2].split(',')))
code = main(['run', sys.argv[1], '--stop-time', '1', '--out', sys.argv[3] + '/a', '--no-plot'])
plain = loaded()
code2 = main(['run', sys.argv[1], '--stop-time', '1', '--out', sys.argv[3] + '/b'])
print(json.dumps({'codes': [code, code2], 'plain': plain, 'pyplot': 'matplotlib.pyplot' in
                  sys.modules, 'matplotlib': 'matplotlib' in sys.modules}))
"""


def test_a_plain_run_imports_no_plotting_and_a_plot_no_pyplot(tmp_path):
    """One process (imports are per process): a --no-plot run, then a run with its plot."""
    ours()
    done = subprocess.run([sys.executable, "-c", _RUNS, str(REPO / "scenarios" / "default.yaml"),
                           ",".join(NOT_FOR_A_PLAIN_RUN), str(tmp_path)],
                          capture_output=True, text=True, check=True, cwd=tmp_path)
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert seen["codes"] == [0, 0]
    assert seen["plain"] == []
    assert not (tmp_path / "a" / "plot.png").exists()
    assert json.loads((tmp_path / "a" / "run.json").read_text())["plot"] is False
    assert (tmp_path / "b" / "plot.png").stat().st_size > 10_000
    assert seen["matplotlib"] and not seen["pyplot"]


def test_versions_are_read_by_the_names_of_the_installed_distributions():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert DISTRIBUTIONS[0] == project["name"]  # the distribution that installs cosim
    pinned = {d.split("==")[0] for d in project["dependencies"]}
    assert set(DISTRIBUTIONS[1:]) <= pinned
    found = versions()
    assert found[project["name"]] == project["version"]
    assert all(found[name] for name in DISTRIBUTIONS)
