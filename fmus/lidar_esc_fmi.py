"""Shared plumbing of the lidar-esc FMUs (bundled into each one under this unique name).

Only the wrappers in fmus/ and this module know about pythonfmu. A wrapper declares its
variables with ``declare`` and keeps its model in ``self.model``; the FMU state then holds the
registered variables *and* the model's whole internal state (filters, counters, RNG), pickled so
that it also survives fmi2SerializeFMUstate.
"""

from __future__ import annotations

import base64
import os
import pickle
import sys

from pythonfmu import (
    Boolean,
    Fmi2Causality,
    Fmi2Initial,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)

KINDS = {float: Real, int: Integer, bool: Boolean, str: String}
CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
             "parameter": Fmi2Causality.parameter}
VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
               "tunable": Fmi2Variability.tunable, "fixed": Fmi2Variability.fixed}


class LidarEscSlave(Fmi2Slave):
    """Base of our slaves: variable declaration and full-state get/set."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._use_own_resources()
        self.author = "lidar-esc"
        self.license = "MIT"
        self.model = None
        self._names: dict[type, dict[int, str]] = {k: {} for k in KINDS.values()}

    def _use_own_resources(self) -> None:
        """Make later imports of the bundled package find *this* instance's files.

        The interpreter keeps the package from the first instance, whose extracted folder may
        be gone by now; a lazy import would then fail. Our folder goes first on its path.
        """
        package = sys.modules.get(f"{type(self).__module__}_models")
        if package is not None and self.resources:
            here = os.path.join(self.resources, package.__name__)
            if here not in package.__path__:
                package.__path__.insert(0, here)

    def declare(self, name: str, value, causality: str, variability: str | None = None,
                description: str = "") -> None:
        """Register attribute ``name`` (initialised to ``value``) as an FMI variable."""
        setattr(self, name, value)
        if variability is None:
            variability = {"input": "continuous", "output": "continuous",
                           "parameter": "tunable"}[causality]
            if not isinstance(value, float) and variability == "continuous":
                variability = "discrete"
        kind = KINDS[type(value)]
        # Outputs start exactly at their declared value, so they are no initial unknowns.
        initial = Fmi2Initial.exact if causality == "output" else None
        var = kind(name, causality=CAUSALITY[causality], variability=VARIABILITY[variability],
                   initial=initial, description=description)
        self.register_variable(var)
        self._names[kind][var.value_reference] = name

    def declare_feature_inputs(self) -> None:
        """The scan features R, I, beta, PN, FOV and valid, as inputs (EI and ESC read them)."""
        for name in ("R", "I", "beta", "PN", "FOV"):
            self.declare(name, 0.0, "input")
        self.declare("valid", False, "input")

    # pythonfmu's own get/set call a getter lambda and an isinstance per variable; these read
    # the attributes directly, and raise the same TypeError for a reference of another type.
    def _get(self, kind, convert, vrs):
        names = self._names[kind]
        try:
            return [convert(getattr(self, names[vr])) for vr in vrs]
        except KeyError as exc:
            raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type "
                            f"{kind.__name__}!") from None

    def _set(self, kind, vrs, values) -> None:
        names = self._names[kind]
        for vr in vrs:
            if vr not in names:
                raise TypeError(f"Variable with valueReference={vr} is not of type "
                                f"{kind.__name__}!")
        for vr, value in zip(vrs, values, strict=False):
            setattr(self, names[vr], value)

    def get_real(self, vrs):
        return self._get(Real, float, vrs)

    def get_integer(self, vrs):
        return self._get(Integer, int, vrs)

    def get_boolean(self, vrs):
        return self._get(Boolean, bool, vrs)

    def get_string(self, vrs):
        return self._get(String, str, vrs)

    def set_real(self, vrs, values) -> None:
        self._set(Real, vrs, values)

    def set_integer(self, vrs, values) -> None:
        self._set(Integer, vrs, values)

    def set_boolean(self, vrs, values) -> None:
        self._set(Boolean, vrs, values)

    def set_string(self, vrs, values) -> None:
        self._set(String, vrs, values)

    def _get_fmu_state(self) -> dict:
        state = super()._get_fmu_state()
        state["__model__"] = base64.b64encode(pickle.dumps(self.model)).decode("ascii")
        return state

    def _set_fmu_state(self, state: dict) -> None:
        state = dict(state)
        self.model = pickle.loads(base64.b64decode(state.pop("__model__")))
        super()._set_fmu_state(state)
