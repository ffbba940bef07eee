"""Shared test helpers: the built FMUs and a way to build small foreign FMUs."""

from __future__ import annotations

import textwrap
from pathlib import Path

from fmus.build import build_fmus

REPO = Path(__file__).resolve().parents[1]
FMU_DIR = REPO / "build" / "fmus"

FAULT = """
    import os

    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


    class Faulty(Fmi2Slave):
        '''y = t; at fail_at it raises (mode 0), returns fmi2Discard (1), outputs NaN (2) or
        kills its process (3).'''

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.y, self.fail_at, self.mode = 0.0, 1.0, 0
            self.register_variable(Real("y", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))
            self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.tunable))

        def exit_initialization_mode(self):
            if self.fail_at < 0:
                raise ValueError("fail_at must be >= 0")

        def do_step(self, t, h):
            self.y = t + h
            if t + 1e-9 >= self.fail_at:
                if self.mode == 0:
                    raise RuntimeError("injected fault")
                if self.mode == 1:
                    return False
                if self.mode == 3:
                    os._exit(3)
                self.y = float("nan")
            return True
"""


def _stamp(dest: Path) -> tuple:
    """Name, size and mtime of every file build_fmus reads (models/, models/data/, fmus/) and
    of the FMUs in ``dest``: unchanged, build_fmus would find every FMU up to date."""
    files = [*sorted((REPO / "models").rglob("*")), *sorted((REPO / "fmus").glob("*.py")),
             *sorted(dest.glob("*.fmu"))]
    return tuple((str(f), st.st_size, st.st_mtime_ns) for f in files
                 if f.is_file() and "__pycache__" not in f.parts for st in [f.stat()])


_BUILT: dict[tuple[Path, int], tuple[tuple, dict[str, Path]]] = {}


def _built(dest: Path, fmi_version: int) -> dict[str, Path]:
    """build_fmus(dest), which checks every FMU against a hash of its sources (about 0.2 s a
    call), again only once a source or an FMU in ``dest`` changed since this process's last
    call."""
    key = (dest, fmi_version)
    stamp = _stamp(dest)
    if key not in _BUILT or _BUILT[key][0] != stamp:
        fmus = build_fmus(dest, fmi_version=fmi_version)
        _BUILT[key] = (_stamp(dest), fmus)
    return dict(_BUILT[key][1])


def ours() -> dict[str, Path]:
    """Our five FMUs, built once per source change (make fmus does the same)."""
    return _built(FMU_DIR, 2)


def ours3() -> dict[str, Path]:
    """The same five as FMI 3.0 FMUs (pythonfmu3), in build/fmus3."""
    return _built(REPO / "build" / "fmus3", 3)


def build_foreign(tmp: Path, name: str, source: str, project_files=()) -> Path:
    """Build a small pythonfmu FMU from ``source`` (a module defining class ``name``)."""
    from pythonfmu.builder import FmuBuilder

    script = tmp / f"{name.lower()}_slave.py"
    script.write_text(textwrap.dedent(source))
    return FmuBuilder.build_FMU(script, dest=tmp / f"{name}.fmu", project_files=list(project_files))


def as_if_killed(run: Path) -> Path:
    """A finished run's folder as a kill after its last checkpoint leaves it: summary.json
    still says running (a resume of a run that ended has nothing to do)."""
    (run / "summary.json").write_text('{"status": "running"}\n')
    return run
