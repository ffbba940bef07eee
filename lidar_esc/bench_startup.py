"""``make bench``'s start-up figures: ``lidar-esc run`` of the default scenario for 10 s,
timed as a whole process (start-up, imports, loading, the run, its files), as a user runs it.

* startup_s, startup_cpu_s: the run with ``--no-plot``, wall and CPU (user + system) seconds;
* run_10s_with_plot_s: the same run drawing its plot.png;
* plot_s: what the plot adds (matplotlib's import and the figure), the difference of the two
  runs taken pair by pair.

The two runs alternate, pair after pair, so a change in the machine's load shifts both; one
pair first is not counted (the files it reads come into the page cache). Medians are quoted.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "scenarios" / "default.yaml"


def _command() -> list[str]:
    """The console script next to this interpreter, or the module if there is none."""
    script = Path(sys.executable).with_name("lidar-esc")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "lidar_esc.cli"]


def _timed(argv: list[str], cwd: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one process, CPU from the kernel's account of the reaped child."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def bench_startup(pairs: int = 5) -> dict[str, tuple[float, str]]:
    """The figures above, from ``pairs`` counted pairs of runs."""
    plain, plotted, cpu = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(pairs + 1):
            base = [*_command(), "run", str(DEFAULT), "--stop-time", "10", "--out"]
            wall, used = _timed([*base, f"{tmp}/{k}-plain", "--no-plot"], tmp)
            with_plot, _ = _timed([*base, f"{tmp}/{k}-plot"], tmp)
            if k:  # the first pair warms the page cache
                plain.append(wall)
                cpu.append(used)
                plotted.append(with_plot)
    return {"startup_s": (statistics.median(plain), "s"),
            "startup_cpu_s": (statistics.median(cpu), "s"),
            "run_10s_with_plot_s": (statistics.median(plotted), "s"),
            "plot_s": (statistics.median(b - a for a, b in zip(plain, plotted, strict=True)),
                       "s")}
