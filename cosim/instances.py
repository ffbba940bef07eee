"""Where an execution gets its component instances from, and where it gives them back.

Both lenders make an instance the one way, ``spec.kind.instance`` (an FMU is extracted into a
folder of its own; a ``python:`` component is a class of this process and needs none).
``FreshInstances`` makes every instance for one run and frees it afterwards; instances of one
spec it lends at once (a live run's spares) share one extraction. ``InstancePool`` keeps them
for the next run in the same process: each FMU is extracted and instantiated once, and
fmi2Reset between runs, as FMPy's ``efficient_loops`` example does. Instantiating our five
Python FMUs costs about a second (the interpreter imports numpy, scipy and the models); a
reset costs milliseconds, and pythonfmu leaks memory per instantiation.
"""

from __future__ import annotations

import threading
from pathlib import Path

from cosim.interface import Component
from cosim.tempdirs import TempDir


class FreshInstances:
    """New instances, freed when released."""

    def __init__(self) -> None:
        self._tmp = TempDir("run")
        self.workdir = str(self._tmp.path)
        self._folders: dict[tuple[str, str], Path] = {}

    def acquire(self, spec) -> Component:
        key = (spec.kind.reference(spec), spec.name)
        if key not in self._folders:
            self._folders[key] = Path(self.workdir) / f"{len(self._folders)}_{spec.name}"
        return spec.kind.instance(spec, self._folders[key])

    def release(self, comp: Component) -> None:
        comp.free()

    def close(self) -> None:
        self._tmp.cleanup()


class InstancePool:
    """Instances that outlive a run. Use one pool per process; it is not thread-safe."""

    def __init__(self, parent: str | None = None) -> None:
        """``parent``: where to extract the FMUs (default: the system's temporary folder)."""
        # A Dask worker's pool lives as long as its process; the folder goes when it exits.
        self._tmp = TempDir("pool", parent)
        self.workdir = str(self._tmp.path)
        self._idle: dict[tuple, Component] = {}
        self.instantiated = 0  # how many instances this pool created
        self.reused = 0

    def acquire(self, spec) -> Component:
        key = spec.kind.pool_key(spec)
        comp = self._idle.pop(key, None)
        if comp is not None:
            self.reused += 1
            return comp
        self.instantiated += 1
        comp = spec.kind.instance(spec, Path(self.workdir) / f"{self.instantiated}_{spec.name}")
        comp.pool_key = key
        return comp

    def release(self, comp: Component) -> None:
        """Reset the instance for the next run; free it if it failed badly, cannot reset, or
        its FMU file changed since it was extracted (a rebuilt FMU gets new instances)."""
        key = comp.pool_key
        current = key is not None and key == comp.spec.kind.pool_key(comp.spec)
        if current and key not in self._idle and comp.reset():
            self._idle[key] = comp
        else:
            comp.free()
        if key is not None:  # idle instances of an older build of the same FMU and instance
            for stale in [k for k in self._idle if (k[0], k[-1]) == (key[0], key[-1])
                          and k != key]:
                self._idle.pop(stale).free()

    def close(self) -> None:
        for comp in self._idle.values():
            comp.free()
        self._idle.clear()
        self._tmp.cleanup()

    def __enter__(self) -> InstancePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_LOCAL = threading.local()


def thread_pool(parent: str | None = None) -> InstancePool:
    """This thread's pool, made on first use (``parent`` applies then): for a worker process
    that runs many runs, such as a Dask worker or a process-pool worker of the reproduction."""
    if getattr(_LOCAL, "pool", None) is None:
        _LOCAL.pool = InstancePool(parent)
    return _LOCAL.pool
