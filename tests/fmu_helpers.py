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


def ours() -> dict[str, Path]:
    """Our five FMUs, built once per source change (make fmus does the same)."""
    return build_fmus(FMU_DIR)


def ours3() -> dict[str, Path]:
    """The same five as FMI 3.0 FMUs (pythonfmu3), in build/fmus3."""
    return build_fmus(REPO / "build" / "fmus3", fmi_version=3)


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
