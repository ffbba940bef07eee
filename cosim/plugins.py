"""Named metric-and-plot plug-ins a scenario may ask for (``metrics: NAME``).

The master core knows only this interface: ``metrics(table, scenario, applied) -> dict``
and ``plot(table, out, summary)`` (the run's summary.json as a dict, so that a finished run
can be plotted again from its folder). ``table`` is the run's results file read back
(``cosim.observers.ResultsTable``): its ``columns`` ('time', then 'instance.variable'), its
length, and ``blocks(names)``, each call a new pass over those columns as float arrays of up
to ``ResultsTable.BLOCK`` rows; the run keeps no rows in memory, so its memory does not grow
with its length. ``ColumnsTable`` offers the same over columns in memory. ``out`` is a binary
file to write the PNG to (the run opens it in its locked folder), and ``applied`` lists what
the run's events set, and when: ``[{"t": 60.0, "set": {"sensor.od": 0.6}}, ...]``.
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
