"""lidar-esc, the application: the CLI, the reproduction, reports, plots, metrics and bench.

It builds on ``models`` (physics and algorithms), ``fmus`` (their FMU wrappers) and ``cosim``
(the generic co-simulation master).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("lidar-esc")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
