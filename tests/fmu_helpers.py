"""Shared test helpers: the built FMUs and a way to build small foreign FMUs."""

from __future__ import annotations

import textwrap
from pathlib import Path

from fmus.build import build_fmus

REPO = Path(__file__).resolve().parents[1]
FMU_DIR = REPO / "build" / "fmus"


def ours() -> dict[str, Path]:
    """Our five FMUs, built once per source change (make fmus does the same)."""
    return build_fmus(FMU_DIR)


def build_foreign(tmp: Path, name: str, source: str, project_files=()) -> Path:
    """Build a small pythonfmu FMU from ``source`` (a module defining class ``name``)."""
    from pythonfmu.builder import FmuBuilder

    script = tmp / f"{name.lower()}_slave.py"
    script.write_text(textwrap.dedent(source))
    return FmuBuilder.build_FMU(script, dest=tmp / f"{name}.fmu", project_files=list(project_files))
