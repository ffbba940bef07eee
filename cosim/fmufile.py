"""An FMU file read before anything runs: its archive and XML checked (``cosim.archive``), its
model description validated (FMPy), its FMI version, and its binary for this platform."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

from cosim.errors import ConfigError, SystemWarning, exhausted, reason

# FMPy's one check whose failure the master does not depend on: a unit name without a
# UnitDefinition (OpenModelica writes unit="1" on gains without defining it). Such a unit is
# compared by its name alone (cosim.units), and `fmpy simulate` runs the FMU.
_TOLERATED = re.compile(r'The unit "[^"]*" of variable "[^"]*" \(line \d+\) is not defined\.')


def read_model_checked(path: str) -> tuple[object, list[str]]:
    """(the model description, FMPy's problems with it that the master tolerates): validated
    against the FMI schema and FMPy's checks, of which only an undefined unit is let pass."""
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError

    try:
        return read_model_description(path, validate=True), []
    except ValidationError as exc:
        problems = list(exc.problems or [])
        if not problems or not all(_TOLERATED.fullmatch(p) for p in problems):
            raise
    return read_model_description(path, validate=False), problems


def read_fmu(path: Path, where: str):
    """The FMU's model description, once the archive and its XML passed ``cosim.archive``."""
    from cosim.archive import check_xml, check_zip, read_member

    if not path.exists():
        raise ConfigError(f"{where}: FMU {path} not found (build it there first, or fix the path, "
                          "which is relative to the system file)")
    check_zip(path, where, "FMU")
    xml = read_member(path, "modelDescription.xml", f"{where}: {path}")
    if xml is None:
        raise ConfigError(f"{where}: {path} has no modelDescription.xml; it is not an FMU")
    check_xml(xml, f"{where}: {path}: modelDescription.xml")
    try:
        md, tolerated = read_model_checked(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
        limit = exhausted(exc)  # a limit of this process (too many open files), not the FMU's
        if limit is not None:
            raise OSError(limit.errno, limit.strerror, str(path)) from None
        raise ConfigError(f"{where}: {path} has an invalid modelDescription.xml: "
                          f"{reason(exc)}") from None
    if tolerated:
        more = f" (and {len(tolerated) - 1} more)" if len(tolerated) > 1 else ""
        warnings.warn(f"{where}: {path.name}: {tolerated[0]}{more}; such a unit is compared by "
                      "its name alone", SystemWarning, stacklevel=2)
    if md.fmiVersion == "1.0":
        raise ConfigError(f"{where}: {path} is an FMI 1.0 FMU; the master runs FMI 2.0 and 3.0 "
                          "co-simulation FMUs, whose Initialization Mode, FMU state and reset "
                          "its initial-value propagation, checkpoints and instance reuse need; "
                          "export the model as FMI 2.0 or 3.0, or run it alone with "
                          "fmpy.simulate_fmu")
    known = md.fmiVersion == "2.0" or FMI3_VERSION.fullmatch(str(md.fmiVersion))
    if not known or md.coSimulation is None:
        lacks = ", without co-simulation" if known else ""
        raise ConfigError(f"{where}: {path} is not an FMI 2.0 or 3.0 co-simulation FMU (it is "
                          f"FMI {md.fmiVersion}{lacks})")
    if known and md.fmiVersion != "2.0" and FMI3_VERSION.fullmatch(md.fmiVersion)[1] != "0":
        warnings.warn(f"{where}: {path} is FMI {md.fmiVersion}; the master runs it as FMI 3.0",
                      SystemWarning, stacklevel=2)
    return md  # its binary is checked where it is loaded (``check_binary``): info needs none


# Every fmiVersion the FMI 3.0 schema allows (fmi3ModelDescription.xsd): 3.0, 3.0.1 (Dymola's),
# 3.1-rc; a minor version other than 0 is run as 3.0, with a warning.
FMI3_VERSION = re.compile(r"3[.](0|[1-9][0-9]*)([.](0|[1-9][0-9]*))?(-.+)?")


def binary_member(md) -> tuple[str, str]:
    """(the platform, the archive member of the shared library) FMPy loads for ``md`` here."""
    import fmpy

    fmi3 = str(md.fmiVersion).startswith("3")
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    suffix = fmpy.sharedLibraryExtension
    return platform, f"binaries/{platform}/{md.coSimulation.modelIdentifier}{suffix}"


def check_binary(path: Path, md, where: str) -> None:
    """The FMU holds a binary for this platform (before it is extracted and loaded)."""
    import zipfile

    platform, member = binary_member(md)
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    if member not in names:
        built = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]})
        has = f"it has binaries for {', '.join(built)} only" if built else "it has no binaries"
        raise ConfigError(f"{where}: {path} has no binary for this platform ({platform}: "
                          f"{member}); {has}; build it for {platform}")
