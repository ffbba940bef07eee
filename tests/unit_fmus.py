"""The tests' C FMUs (tests/c_build.py) with units: a copy whose model description defines
``UnitDefinitions`` and gives some variables a unit, for the unit-conversion tests."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path


def with_units(fmu: Path, dst: Path, units: dict[str, str], variables: dict[str, str]) -> Path:
    """A copy of ``fmu`` defining ``units`` ({name: BaseUnit element or ''}) and giving each
    of ``variables`` ({variable: unit}) its unit."""
    defs = "<UnitDefinitions>" + "".join(f'<Unit name="{n}">{base}</Unit>'
                                         for n, base in units.items()) + "</UnitDefinitions>"
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                text = re.sub(r"(<CoSimulation[^>]*/>)", lambda m: m[1] + defs, data.decode(),
                              count=1)
                for name, unit in variables.items():
                    head, _, tail = text.partition(f'name="{name}" ')
                    text = head + f'name="{name}" ' + tail.replace("<Real", f'<Real unit="{unit}"',
                                                                   1)
                data = text.encode()
            zout.writestr(item, data)
    return dst
