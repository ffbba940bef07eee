"""Shared plumbing of the lidar-esc FMUs (bundled into each one under this unique name).

Only the wrappers in fmus/ and this module know about pythonfmu. A wrapper declares its
variables with ``declare`` and keeps its model in ``self.model``; the FMU state then holds the
registered variables *and* the model's whole internal state (filters, counters, RNG), so that
it also survives fmi2SerializeFMUstate.

The model's state is JSON data, never a pickle (``encode_state``/``decode_state``): numbers,
strings, lists and tagged structures for tuples, deques, numpy arrays, numpy random
generators, enums and the model classes of this FMU's own bundled package. Decoding builds
only those: it never calls a constructor, ``__reduce__`` or anything a state could name, so a
tampered state can at worst be refused, never run code.
"""

from __future__ import annotations

import collections
import enum
import importlib
import math
import os
import sys

# One declaration, two back-ends: fmus/build.py sets 3 in the copy an FMI 3.0 build bundles.
FMI_VERSION = 2

if FMI_VERSION == 3:
    from pythonfmu3 import Boolean, String
    from pythonfmu3 import Float64 as Real
    from pythonfmu3 import Fmi3Causality as Causality
    from pythonfmu3 import Fmi3Initial as Initial
    from pythonfmu3 import Fmi3Slave as Slave
    from pythonfmu3 import Fmi3Variability as Variability
    from pythonfmu3 import Int32 as Integer
else:
    from pythonfmu import Boolean, Integer, Real, String
    from pythonfmu import Fmi2Causality as Causality
    from pythonfmu import Fmi2Initial as Initial
    from pythonfmu import Fmi2Slave as Slave
    from pythonfmu import Fmi2Variability as Variability

KINDS = {float: Real, int: Integer, bool: Boolean, str: String}
STATE_VERSION = 1
_MAX_DEPTH = 64


def encode_state(obj, depth: int = 0):
    """JSON data for a model object graph (see the module docstring)."""
    import numpy as np

    if depth > _MAX_DEPTH:
        raise ValueError("model state nests too deeply")
    e = lambda v: encode_state(v, depth + 1)  # noqa: E731
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, enum.Enum):
        return {"$enum": f"{type(obj).__module__}:{type(obj).__qualname__}", "v": obj.value}
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else {"$float": repr(v)}
    if isinstance(obj, list):
        return [e(v) for v in obj]
    if isinstance(obj, tuple):
        return {"$tuple": [e(v) for v in obj]}
    if isinstance(obj, collections.deque):
        return {"$deque": [e(v) for v in obj], "maxlen": obj.maxlen}
    if isinstance(obj, dict):
        return {"$dict": [[e(k), e(v)] for k, v in obj.items()]}
    if isinstance(obj, np.ndarray):
        return {"$array": [e(v) for v in obj.ravel().tolist()], "shape": list(obj.shape),
                "dtype": obj.dtype.str}
    if isinstance(obj, np.random.Generator):
        return {"$rng": e(obj.bit_generator.state)}
    cls = type(obj)
    if not cls.__module__.split(".")[0].endswith("models"):
        raise TypeError(f"cannot put a {cls.__module__}.{cls.__qualname__} in a model state")
    fields = obj.__dict__ if hasattr(obj, "__dict__") else {}
    return {"$obj": f"{cls.__module__}:{cls.__qualname__}",
            "fields": {k: e(v) for k, v in fields.items()}}


def _model_class(ref: str, package: str):
    module, _, name = ref.partition(":")
    if module.split(".")[0] != package or not name.isidentifier():
        raise ValueError(f"model state names {ref!r}, which is not a class of {package}")
    cls = getattr(importlib.import_module(module), name, None)
    if not isinstance(cls, type) or cls.__module__ != module:
        raise ValueError(f"model state names {ref!r}, which is not a class of {package}")
    return cls


def decode_state(doc, package: str, depth: int = 0):
    """The model object graph from ``encode_state``'s data, built only from the types it
    allows; anything else raises ValueError."""
    import numpy as np

    if depth > _MAX_DEPTH:
        raise ValueError("model state nests too deeply")
    d = lambda v: decode_state(v, package, depth + 1)  # noqa: E731
    if doc is None or isinstance(doc, bool | int | float | str):
        return doc
    if isinstance(doc, list):
        return [d(v) for v in doc]
    if not isinstance(doc, dict) or len(doc) > 3:
        raise ValueError(f"model state has an unknown entry of type {type(doc).__name__}")
    if "$float" in doc:
        if doc["$float"] not in ("inf", "-inf", "nan"):
            raise ValueError("model state has a bad float")
        return float(doc["$float"])
    if "$tuple" in doc:
        return tuple(d(v) for v in doc["$tuple"])
    if "$deque" in doc:
        maxlen = doc.get("maxlen")
        if maxlen is not None and (not isinstance(maxlen, int) or maxlen < 0):
            raise ValueError("model state has a bad deque length")
        return collections.deque((d(v) for v in doc["$deque"]), maxlen)
    if "$dict" in doc:
        return {d(k): d(v) for k, v in doc["$dict"]}
    if "$array" in doc:
        dtype = np.dtype(doc["dtype"])
        if dtype.kind not in "biuf":
            raise ValueError("model state has an array of a non-numeric type")
        return np.array([d(v) for v in doc["$array"]], dtype=dtype).reshape(doc["shape"])
    if "$rng" in doc:
        state = d(doc["$rng"])
        bits = getattr(np.random, str(state.get("bit_generator")), None)
        if bits is None or not isinstance(bits, type) or not issubclass(
                bits, np.random.BitGenerator):
            raise ValueError("model state names an unknown bit generator")
        rng = np.random.Generator(bits())
        rng.bit_generator.state = state
        return rng
    if "$enum" in doc:
        cls = _model_class(doc["$enum"], package)
        if not issubclass(cls, enum.Enum):
            raise ValueError(f"model state names {doc['$enum']!r} as an enum")
        return cls(doc["v"])
    if "$obj" in doc:
        cls = _model_class(doc["$obj"], package)
        if issubclass(cls, BaseException):
            raise ValueError(f"model state names {doc['$obj']!r}")
        obj = object.__new__(cls)
        for k, v in dict(doc.get("fields", {})).items():
            if not isinstance(k, str) or not k.isidentifier():
                raise ValueError("model state has a bad field name")
            object.__setattr__(obj, k, d(v))
        if hasattr(cls, "check_state"):  # its numbers in range, like every other input
            obj.check_state()
        return obj
    raise ValueError(f"model state has an unknown entry {sorted(doc)}")
CAUSALITY = {"input": Causality.input, "output": Causality.output,
             "parameter": Causality.parameter}
VARIABILITY = {"continuous": Variability.continuous, "discrete": Variability.discrete,
               "tunable": Variability.tunable, "fixed": Variability.fixed}


# What the FMUs import at run time besides the standard library (tests block the rest);
# developed and tested with numpy 2.4.6. Also in each FMU's resources/requirements.txt.
RUNTIME_REQUIREMENT = "numpy>=2.0,<3"


class LidarEscSlave(Slave):
    """Base of our slaves: variable declaration and full-state get/set."""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.description = (f"{cls.description}. Runs in Python 3.10+ with "
                           f"{RUNTIME_REQUIREMENT} only (resources/requirements.txt)")

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._use_own_resources()
        self.author = "lidar-esc"
        self.license = "MIT"
        self.model = None
        self._names: dict[type, dict[int, str]] = {k: {} for k in KINDS.values()}
        if FMI_VERSION == 3:  # FMI 3.0 wants exactly one independent variable
            self.time = 0.0
            var = Real("time", causality=Causality.independent,
                       variability=Variability.continuous)
            self.register_variable(var)
            self._names[Real][var.value_reference] = "time"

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
        initial = Initial.exact if causality == "output" else None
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

    # pythonfmu3 calls these by FMI 3.0's type names.
    get_float64, get_int32, set_float64, set_int32 = get_real, get_integer, set_real, set_integer

    def _get_fmu_state(self) -> dict:
        state = super()._get_fmu_state()
        state["__model__"] = {"version": STATE_VERSION, "model": encode_state(self.model)}
        return state

    def _set_fmu_state(self, state: dict) -> None:
        state = dict(state)
        model = state.pop("__model__", None)
        if not isinstance(model, dict) or model.get("version") != STATE_VERSION:
            raise ValueError(f"an FMU state of another format (version {STATE_VERSION} "
                             "expected); it was not loaded")
        names = {n for by_vr in self._names.values() for n in by_vr.values()}
        unknown = set(state) - names
        if unknown:
            raise ValueError(f"an FMU state with unknown variables {sorted(unknown)[:3]}")
        # Only this FMU's own bundled model package may be named (fmus/build.py names it).
        self.model = decode_state(model["model"], f"{type(self).__module__}_models")
        super()._set_fmu_state(state)
