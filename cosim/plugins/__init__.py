"""Named metric-and-plot plug-ins a scenario may ask for (``metrics: NAME``).

The master core knows only this interface: ``metrics(columns, scenario) -> dict`` and
``plot(columns, path, scenario)``, where ``columns`` maps 'time' and 'instance.variable' to
arrays. Domain knowledge (what a LiDAR range is) lives in the plug-in, not in the master.
"""

from __future__ import annotations

import importlib

PLUGINS = {"lidar-esc": "cosim.plugins.lidar_esc"}


def plugin(name: str):
    return importlib.import_module(PLUGINS[name])
