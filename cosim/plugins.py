"""Named metric-and-plot plug-ins a scenario may ask for (``metrics: NAME``).

The master core knows only this interface: ``metrics(columns, scenario, applied) -> dict``
and ``plot(columns, out, summary)`` (the run's summary.json as a dict, so that a finished
run can be plotted again from its folder), where ``columns`` maps 'time' and 'instance.variable' to
arrays, ``out`` is a binary file to write the PNG to (the run opens it in its locked folder),
and ``applied`` lists what the run's events set, and when:
``[{"t": 60.0, "set": {"sensor.od": 0.6}}, ...]``. A plug-in that also has
``metrics_table(table, scenario, applied)`` and ``plot_table(table, out, summary)`` is given
the run's results file instead (``cosim.observers.ResultsTable``, read back in streaming
passes), and the run then keeps no rows in memory: its memory does not grow with its length.
Plug-ins register as entry points of the
group ``cosim.metrics`` (an application declares its own in its pyproject.toml), so the master
names none of them.
"""

from __future__ import annotations

import functools
from importlib.metadata import entry_points

GROUP = "cosim.metrics"


@functools.lru_cache(maxsize=1)
def _registered() -> tuple:
    """The group's entry points, read once per process: reading every installed package's
    metadata took about 8 ms, twice per run of a sweep."""
    return tuple(entry_points(group=GROUP))


def names() -> list[str]:
    """The installed plug-ins' names."""
    return sorted(ep.name for ep in _registered())


def plugin(name: str):
    """The plug-in module registered under ``name``."""
    for ep in _registered():
        if ep.name == name:
            return ep.load()
    raise KeyError(name)
