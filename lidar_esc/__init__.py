"""lidar-esc, the application: the CLI, the reproduction, reports, plots, metrics and bench.

It builds on ``models`` (physics and algorithms), ``fmus`` (their FMU wrappers) and ``cosim``
(the generic co-simulation master).
"""



def __getattr__(name: str) -> str:
    """``__version__``, read from the installed metadata only when asked (importing the
    package stays instant, so Ctrl-C at start-up lands in the CLI's own handler)."""
    if name != "__version__":
        raise AttributeError(name)
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lidar-esc")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"
