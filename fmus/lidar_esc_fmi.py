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
        self.register_variable(kind(name, causality=CAUSALITY[causality],
                                    variability=VARIABILITY[variability], initial=initial,
                                    description=description))

    def _get_fmu_state(self) -> dict:
        state = super()._get_fmu_state()
        state["__model__"] = base64.b64encode(pickle.dumps(self.model)).decode("ascii")
        return state

    def _set_fmu_state(self, state: dict) -> None:
        state = dict(state)
        self.model = pickle.loads(base64.b64decode(state.pop("__model__")))
        super()._set_fmu_state(state)
