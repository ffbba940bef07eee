"""What our model descriptions tell a host beyond what pythonfmu and pythonfmu3 write
(issue 34), added to the generated XML at build time (and to an in-process class's own
description, which the master reads the same way):

* a ``DefaultExperiment``: start 0, step 0.1 s (the loop's macro step, the LS02A's scan);
* the step claim: ``canHandleVariableCommunicationStepSize`` false for the wrappers that
  take one scan per step (sensor, EI, ESC: they refuse any other step), true for those
  that integrate any step (speed controller, carrier), in both builds alike;
* ``dependencies=""`` on every output: each changes only in doStep (no wrapper computes an
  output from an input it is set), so no host need see a direct feedthrough or an algebraic
  loop; outputs ``initial="calculated"`` (the carrier's pose, from x0, y0, heading0) are
  InitialUnknowns depending on the parameters they are calculated from;
* the model's ``version`` (lidar-esc's, plus the FMU's source tag) and, in FMI 3.0 where
  pythonfmu3 leaves it out, its ``description``;
* ``DisplayUnit``s where people read degrees: ``rad`` as ``deg``, ``rad/s`` as ``deg/s``.
"""

from __future__ import annotations

import math
import re
from xml.etree.ElementTree import Element, SubElement

DEFAULT_STEP_S = 0.1
# Display value = factor * value (FMI 2.0 2.2.2, FMI 3.0 2.4.3): degrees per radian.
DISPLAY = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}


def _version(models_package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        own = version("lidar-esc")
    except PackageNotFoundError:  # a source tree that was never installed
        own = "0+unknown"
    tag = re.search(r"_([0-9a-f]{8})_models$", models_package)
    return f"{own}+{tag[1]}" if tag else own


def complete(root: Element, slave, models_package: str, initial_from: dict[str, list[str]],
             variable_step: bool) -> None:
    """Add the items of the module docstring to ``root``, a generated modelDescription.

    ``initial_from``: each calculated output's parameters; ``variable_step``: the claim."""
    fmi3 = root.get("fmiVersion", "").startswith("3")
    root.set("version", _version(models_package))
    if not root.get("description") and getattr(type(slave), "description", None):
        root.set("description", type(slave).description)
    cosim = root.find("CoSimulation")
    cosim.set("canHandleVariableCommunicationStepSize", "true" if variable_step else "false")
    _default_experiment(root)
    _display_units(root)
    _model_structure(root, fmi3, initial_from)


def _default_experiment(root: Element) -> None:
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    # Both schemas: after UnitDefinitions, TypeDefinitions and LogCategories.
    before = ("ModelExchange", "CoSimulation", "ScheduledExecution", "UnitDefinitions",
              "TypeDefinitions", "LogCategories")
    at = max(i for i, child in enumerate(root) if child.tag in before) + 1
    root.insert(at, Element("DefaultExperiment", startTime="0.0",
                            stepSize=repr(DEFAULT_STEP_S)))


def _display_units(root: Element) -> None:
    for unit in root.iterfind("UnitDefinitions/Unit"):
        shown = DISPLAY.get(unit.get("name"))
        if shown and unit.find("DisplayUnit") is None:
            SubElement(unit, "DisplayUnit", name=shown[0], factor=repr(shown[1]))
    for var in root.iter():
        shown = DISPLAY.get(var.get("unit") or "")
        if shown and var.tag in ("Real", "Float64"):
            var.set("displayUnit", shown[0])


def _model_structure(root: Element, fmi3: bool, initial_from: dict[str, list[str]]) -> None:
    variables = list(root.find("ModelVariables"))
    if not fmi3:  # an FMI 2 ScalarVariable: its index (1-based); FMI 3: its valueReference
        def ref(v):
            return str(variables.index(v) + 1)
    else:
        def ref(v):
            return v.get("valueReference")
    by_name = {v.get("name"): v for v in variables}
    outputs = [v for v in variables if v.get("causality") == "output"]
    initial = [v for v in outputs if v.get("initial") == "calculated"]
    structure = root.find("ModelStructure")
    structure.clear()
    if fmi3:
        for v in outputs:
            SubElement(structure, "Output", valueReference=ref(v), dependencies="")
        for v in initial:
            SubElement(structure, "InitialUnknown", valueReference=ref(v), dependencies=" ".join(
                ref(by_name[p]) for p in initial_from[v.get("name")]))
        return
    if outputs:
        node = SubElement(structure, "Outputs")
        for v in outputs:
            SubElement(node, "Unknown", index=ref(v), dependencies="")
    if initial:
        node = SubElement(structure, "InitialUnknowns")
        for v in initial:
            SubElement(node, "Unknown", index=ref(v), dependencies=" ".join(
                ref(by_name[p]) for p in initial_from[v.get("name")]))
