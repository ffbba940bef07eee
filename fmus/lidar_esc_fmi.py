"""Shared plumbing of the lidar-esc wrappers (each FMU bundles its own copy, renamed).

Only the wrappers in fmus/ and this module know about pythonfmu. A wrapper declares its
variables with ``declare`` (name, start value, causality, unit, range, description) and keeps
its model in ``self.model``; the FMU state then holds the registered variables *and* the
model's whole internal state (filters, counters, RNG), so that it also survives
fmi2SerializeFMUstate. The wrappers are ordinary modules (``import fmus.lidar_esc_sensor``)
that the master can also run in-process (``python: fmus.lidar_esc_sensor:LidarSensor``);
fmus/build.py renames them and the model package only inside each FMU.

pythonfmu 0.7 writes no units, ranges or ``UnitDefinitions``; ``to_xml`` adds them to the model
description it generates (FMI 2.0 and 3.0 alike), from the declarations.

The model's state is JSON data, never a pickle (``encode_state``/``decode_state``): numbers,
strings, lists and tagged structures for tuples, deques, numpy arrays, numpy random
generators, enums and the model classes of this FMU's own bundled package. Decoding builds
only those: it never calls a constructor, ``__reduce__`` or anything a state could name, so a
tampered state can at worst be refused, never run code.

At instantiation each FMU also guards its binary's exit (``guard_exit``, which explains why).
"""

from __future__ import annotations

import collections
import enum
import importlib
import math
import os
import sys
import threading
from operator import attrgetter
from pathlib import Path

# One declaration, two back-ends: fmus/build.py sets 3 in the copy an FMI 3.0 build bundles.
FMI_VERSION = 2
# The model package the wrappers import; fmus/build.py names each FMU's own renamed copy here.
MODELS_PACKAGE = "models"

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
_MAX_KEPT = 64  # lists of value references whose names a wrapper keeps, per type (_keep)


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
    derived = getattr(cls, "DERIVED", ())  # caches rebuilt from the rest: not state
    return {"$obj": f"{cls.__module__}:{cls.__qualname__}",
            "fields": {k: e(v) for k, v in fields.items() if k not in derived}}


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
            if not isinstance(k, str) or not k.isidentifier() or k in getattr(
                    cls, "DERIVED", ()):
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

# Every unit a wrapper may declare, as SI base-unit exponents (FMI 2.0 3.6, FMI 3.0 2.4.3).
# "1" is a dimensionless number: a ratio, a count, a cost, the LiDAR's intensity reading.
UNITS = {"1": {}, "m": {"m": 1}, "m2": {"m": 2}, "s": {"s": 1}, "rad": {"rad": 1},
         "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}}
_RANGED = ("Real", "Integer", "Float64", "Int32")  # the elements that take unit, min and max


# The LS02A scans at 10 Hz (thesis Appendix A): the wrappers that take one scan per doStep
# (``scan_clocked``) run at this communication step only.
SCAN_PERIOD_S = 0.1

# What the FMUs import at run time besides the standard library (tests block the rest);
# developed and tested with numpy 2.4.6. Also in each FMU's resources/requirements.txt.
RUNTIME_REQUIREMENT = "numpy>=2.0,<3"


def _number(value) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def annotate(root, declared: dict[str, dict]) -> None:
    """Write each declared variable's unit, min and max into a generated model description
    (pythonfmu's FMI 2.0 ``ScalarVariable/Real`` or pythonfmu3's ``Float64``), and the
    ``UnitDefinitions`` they use right after the co-simulation element, where both schemas
    want it."""
    from xml.etree.ElementTree import Element, SubElement

    used = set()
    for var in root.iter():
        extra = declared.get(var.get("name") or "")
        if extra is None:
            continue
        typed = var if var.tag in _RANGED else next((c for c in var if c.tag in _RANGED), None)
        if typed is None:
            continue
        for key in ("unit", "min", "max"):
            if extra.get(key) is not None and not (key == "unit" and typed.tag.startswith("Int")):
                typed.set(key, _number(extra[key]) if key != "unit" else extra[key])
        if extra.get("unit") and not typed.tag.startswith("Int"):
            used.add(extra["unit"])
    if not used:
        return
    defs = Element("UnitDefinitions")
    for name in sorted(used):
        unit = SubElement(defs, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    kinds = ("ModelExchange", "CoSimulation", "ScheduledExecution")
    at = max(i for i, child in enumerate(root) if child.tag in kinds) + 1
    root.insert(at, defs)


# The exit guard. pythonfmu 0.6.4 to 0.7.0 and pythonfmu3 0.3.4 share an export library that
# keeps the interpreter state in a namespace-scope ``std::shared_ptr<PyState> pyState`` and
# also resets it from an ELF destructor (``onLibraryUnload`` calls the exported
# ``finalizePythonInterpreter``, i.e. ``pyState = nullptr``). At exit() glibc first runs the
# __cxa_atexit handlers, the pointer's static destructor among them, which frees its control
# block; then _dl_fini runs onLibraryUnload, which decrements a counter inside the freed
# block. glibc notices at a later free() (in libgfortran's close_units: "free(): corrupted
# unsorted chunks", SIGABRT) or not at all, as the heap's layout decides. (The first such
# binary in a process is never unloaded: its GNU-unique symbols make it NODELETE. A dlclose
# that does unload one runs onLibraryUnload before the destructors, which is harmless.)
# The guard registers the binary's finalizePythonInterpreter with __cxa_atexit once the
# binary is loaded and instantiating: handlers run last in, first out, so it empties the
# pointer while its block is alive, and the destructor and onLibraryUnload find nothing.
_guarded: set[int] = set()  # the dso handles guarded since the process last unloaded a library
_unloads_seen = [0]
_guard_lock = threading.Lock()


def _glibc() -> bool:
    try:
        return sys.platform.startswith("linux") and os.confstr(
            "CS_GNU_LIBC_VERSION").startswith("glibc")
    except (ValueError, OSError, AttributeError):
        return False


def elf_symbols(data: bytes, table: int) -> tuple[list, list]:
    """(the section headers, [(name's file offset, section index, value)]) of a 64-bit
    little-endian ELF file's symbol tables of type ``table`` (2 .symtab, 11 .dynsym); two
    empty lists for another file."""
    import struct

    if data[:6] != b"\x7fELF\x02\x01":
        return [], []
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]
    symbols = []
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind == table and entsize == 24:  # Elf64_Sym
            strings = sections[link][4]
            symbols += [(strings + name, index, value) for name, _, _, index, value, _ in
                        struct.iter_unpack("<IBBHQQ", data[offset:offset + size])]
    return sections, symbols


def _elf_symbols(path: Path, names: tuple[bytes, ...]) -> dict[bytes, int]:
    """The values of ``names`` in a 64-bit little-endian ELF file's symbol table (.symtab,
    where the hidden ``__dso_handle`` is), each only if it lies in writable or executable
    loaded memory; {} for another file."""
    data = path.read_bytes()
    sections, symbols = elf_symbols(data, 2)
    found = {}
    for at, index, value in symbols:
        flags = sections[index][2] if 0 < index < len(sections) else 0
        if flags & 2 and flags & 5:  # SHF_ALLOC, and SHF_WRITE or SHF_EXECINSTR
            for wanted in names:
                if data.startswith(wanted + b"\0", at):
                    found[wanted] = value
    return found


def _unloads() -> int:
    """How many libraries this process has unloaded so far (dl_iterate_phdr's dlpi_subs)."""
    import ctypes

    class Info(ctypes.Structure):
        _fields_ = [("addr", ctypes.c_void_p), ("name", ctypes.c_char_p),
                    ("phdr", ctypes.c_void_p), ("phnum", ctypes.c_uint16),
                    ("adds", ctypes.c_ulonglong), ("subs", ctypes.c_ulonglong)]

    seen = []

    @ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(Info), ctypes.c_size_t, ctypes.c_void_p)
    def first(info, size, data):
        seen.append(info.contents.subs)
        return 1

    ctypes.CDLL(None).dl_iterate_phdr(first, None)
    return seen[0]


def guard_exit(resources: str | None, model_identifier: str) -> bool:
    """Register the exit guard (above) for this FMU's binary, once per loaded binary.

    The binary is ``binaries/<platform>/<model_identifier>.so`` next to ``resources``; dlopen
    with RTLD_NOLOAD returns it only if this process loaded that very file (glibc compares
    the file's identity, so any path to it works, and a copy or another FMU is never taken).
    Each extracted FMU is a binary of its own and gets a guard of its own.

    The handler is registered under the binary's own dso handle (the hidden ``__dso_handle``,
    found through the file's symbol table and checked in memory: it points to itself). So
    glibc runs it at exit, in order, if the binary is still loaded, and with the binary's own
    destructors if a dlclose unloads it first; then it is gone, and no handler is left
    pointing into unmapped code. (The main program's handle would leave one, and another
    library's handle would run it when that library goes.) Nothing is pinned: an unloaded
    binary's memory is returned. Once a library has been unloaded, an address may hold another
    binary, so the record of what is guarded starts again (a second handler is harmless).

    Returns True if this call registered a guard; a binary without the symbols, a process
    without glibc or an FMU that was not loaded from its folder is left alone.
    """
    if not resources or not _glibc():
        return False
    import ctypes

    libc = ctypes.CDLL(None)
    for binary in sorted(Path(resources).parent.glob(f"binaries/*/{model_identifier}.so")):
        try:
            lib = ctypes.CDLL(str(binary), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue  # not loaded by this process
        try:
            return _register(libc, lib, binary)
        finally:
            libc.dlclose(ctypes.c_void_p(lib._handle))  # the reference RTLD_NOLOAD took
    return False


def _register(libc, lib, binary: Path) -> bool:
    import ctypes

    symbols = (b"finalizePythonInterpreter", b"__dso_handle")
    values = _elf_symbols(binary, symbols)
    if len(values) < 2 or not hasattr(lib, "finalizePythonInterpreter"):
        return False  # not a binary with the defect, or one we cannot see into
    finalize = ctypes.cast(lib.finalizePythonInterpreter, ctypes.c_void_p).value
    handle = finalize - values[symbols[0]] + values[symbols[1]]
    if ctypes.c_void_p.from_address(handle).value != handle:  # crtstuff: h = &h
        return False
    with _guard_lock:
        unloads = _unloads()
        if unloads != _unloads_seen[0]:
            _guarded.clear()
            _unloads_seen[0] = unloads
        if handle in _guarded:
            return False
        register = libc["__cxa_atexit"]
        register.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        if register(finalize, None, handle) != 0:
            return False  # exit() has begun: glibc takes no more handlers
        _guarded.add(handle)
        return True


def _getter(kind, convert):
    """A ``get_real``-like method (one call frame: a host calls it every step)."""
    def get(self, vrs) -> list:
        if self.model is None and self._initial_from:
            self._calculate_initial()
        kept = self._kept[kind].get(tuple(vrs)) or self._keep(kind, vrs)
        return list(map(convert, kept[1](self)))
    return get


def _setter(kind):
    """A ``set_real``-like method: the values go into the instance's __dict__ in one update
    where no name is a descriptor of the class (every declared variable is an attribute)."""
    def put(self, vrs, values) -> None:
        kept = self._kept[kind].get(tuple(vrs)) or self._keep(kind, vrs)
        if kept[2]:
            self.__dict__.update(zip(kept[0], values, strict=False))
        else:
            for name, value in zip(kept[0], values, strict=False):
                setattr(self, name, value)
    return put


class LidarEscSlave(Slave):
    """Base of our slaves: variable declaration and full-state get/set.

    ``scan_clocked``: the model takes one scan per doStep, so the FMU declares no variable
    communication step and refuses any step but ``SCAN_PERIOD_S`` (``check_scan_step``)."""

    scan_clocked = False

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.description = (f"{cls.description}. Runs in Python 3.10+ with "
                           f"{RUNTIME_REQUIREMENT} only (resources/requirements.txt)")

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        guard_exit(self.resources, self.modelName)
        self._use_own_resources()
        self.author = "lidar-esc"
        self.license = "MIT"
        self.model = None
        self._names: dict[type, dict[int, str]] = {k: {} for k in KINDS.values()}
        # per kind: references -> (names, getter, plain); see _keep
        self._kept: dict[type, dict[tuple, tuple]] = {k: {} for k in KINDS.values()}
        self._declared: dict[str, dict] = {}
        self._initial_from: dict[str, str] = {}  # calculated output -> the parameter it copies
        if FMI_VERSION == 3:  # FMI 3.0 wants exactly one independent variable
            self.time = 0.0
            var = Real("time", causality=Causality.independent,
                       variability=Variability.continuous)
            self.register_variable(var)
            self._names[Real][var.value_reference] = "time"
            self._declared["time"] = {"unit": "s"}

    def _use_own_resources(self) -> None:
        """Make later imports of the bundled package find *this* instance's files.

        The interpreter keeps the package from the first instance, whose extracted folder may
        be gone by now; a lazy import would then fail. Our folder goes first on its path.
        """
        package = sys.modules.get(MODELS_PACKAGE)
        if package is not None and self.resources:
            here = os.path.join(self.resources, MODELS_PACKAGE)
            if os.path.isdir(here) and here not in package.__path__:
                package.__path__.insert(0, here)

    def package_data(self, folder: str) -> str:
        """A data folder of the model package: this instance's own resources in an FMU, the
        installed package when the class runs in-process."""
        if self.resources:
            here = os.path.join(self.resources, MODELS_PACKAGE, folder)
            if os.path.isdir(here):
                return here
        return os.path.join(os.path.dirname(sys.modules[MODELS_PACKAGE].__file__), folder)

    def declare(self, name: str, value, causality: str, variability: str | None = None,
                description: str = "", unit: str | None = None, min=None,
                max=None, initial_from: str | None = None) -> None:
        """Register attribute ``name`` (initialised to ``value``) as an FMI variable, with its
        unit (a key of ``UNITS``; Reals only) and declared range. An output with
        ``initial_from`` (a parameter's name) is ``initial="calculated"``: in
        Initialization Mode it reads as that parameter's value."""
        setattr(self, name, value)
        if variability is None:
            variability = {"input": "continuous", "output": "continuous",
                           "parameter": "tunable"}[causality]
            if not isinstance(value, float) and variability == "continuous":
                variability = "discrete"
        if unit is not None and (unit not in UNITS or not isinstance(value, float)):
            raise ValueError(f"{name}: unit {unit!r} is not declared in UNITS or the variable "
                             "is not a Real")
        kind = KINDS[type(value)]
        # Outputs start exactly at their declared value, so they are no initial unknowns,
        # unless calculated from a parameter (fmus/metadata.py lists those).
        initial = (Initial.calculated if initial_from else Initial.exact) \
            if causality == "output" else None
        if initial_from:
            self._initial_from[name] = initial_from
        var = kind(name, causality=CAUSALITY[causality], variability=VARIABILITY[variability],
                   initial=initial, description=description)
        self.register_variable(var)
        self._names[kind][var.value_reference] = name
        self._declared[name] = {"unit": unit, "min": min, "max": max}

    def to_xml(self, model_options: dict | None = None):
        from fmus.metadata import complete

        root = super().to_xml(model_options or {})
        annotate(root, self._declared)
        complete(root, self, MODELS_PACKAGE, {o: [p] for o, p in self._initial_from.items()},
                 variable_step=not self.scan_clocked)
        return root

    def check_scan_step(self, step_size: float) -> None:
        """A scan-clocked model runs at the scan period only (its modelDescription says it
        cannot handle another communication step)."""
        if abs(step_size - SCAN_PERIOD_S) > 1e-9 * SCAN_PERIOD_S:
            raise ValueError(f"{type(self).__name__} takes one LiDAR scan per step, at the "
                             f"LS02A's 10 Hz (thesis Appendix A): the communication step "
                             f"must be {SCAN_PERIOD_S} s, not {step_size!r}")

    def declare_carrier_variables(self) -> None:
        """The carrier slot's velocity commands in, pose out, and the initial pose (tunable
        so that --set can change it between runs; read once, at initialization)."""
        d = self.declare
        d("v_x", 0.0, "input", unit="m/s", description="body x velocity command")
        d("v_y", 0.0, "input", unit="m/s", description="body y velocity command")
        d("w_z", 0.0, "input", unit="rad/s", description="angular velocity command")
        d("x0", 7.0, "parameter", unit="m", description="initial x, read at initialization")
        d("y0", 0.0, "parameter", unit="m", description="initial y, read at initialization")
        d("heading0", 0.0, "parameter", unit="rad",
          description="initial heading, read at initialization")
        d("x", 7.0, "output", unit="m", description="x", initial_from="x0")
        d("y", 0.0, "output", unit="m", description="y", initial_from="y0")
        d("heading", 0.0, "output", unit="rad", description="heading",
          initial_from="heading0")

    def declare_feature_inputs(self) -> None:
        """The scan features R, I, beta, PN, FOV and valid, as inputs (EI and ESC read them)."""
        d = self.declare
        d("R", 0.0, "input", unit="m", min=0.0, description="mean range of valid returns")
        d("I", 0.0, "input", unit="1", min=0.0, description="mean intensity of valid returns")
        d("beta", 0.0, "input", unit="m2", min=0.0, description="R^2 I (thesis Eq. 2.7)")
        d("PN", 0.0, "input", unit="1", min=0.0, description="number of valid returns")
        d("FOV", 0.0, "input", unit="m2", min=0.0, description="pi R^2 PN / 360 "
          "(thesis Eq. 4.1)")
        d("valid", False, "input", description="the scan has at least one valid return")

    # pythonfmu's own get/set call a getter lambda and an isinstance per variable; these read
    # the attributes directly, and raise the same TypeError for a reference of another type.
    # A host asks for the same few lists of references every step: each list's attribute
    # names, one attrgetter for its get, and whether a set may write the instance's __dict__
    # at once, are kept, up to _MAX_KEPT lists.
    def _keep(self, kind, vrs) -> tuple:
        key = tuple(vrs)
        names = self._names[kind]
        try:
            attrs = tuple(names[vr] for vr in key)
        except KeyError as exc:
            raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type "
                            f"{kind.__name__}!") from None
        read = attrgetter(*attrs) if len(attrs) > 1 else (
            (lambda obj, g=attrgetter(*attrs): (g(obj),)) if attrs else (lambda obj: ()))
        # A name the class defines with __set__ (a property, say), or a class with its own
        # __setattr__, must go through setattr.
        plain = type(self).__setattr__ is object.__setattr__ and not any(
            hasattr(type(getattr(type(self), a, None)), "__set__") for a in attrs)
        kept = (attrs, read, plain)
        if len(self._kept[kind]) < _MAX_KEPT:
            self._kept[kind][key] = kept
        return kept

    def _calculate_initial(self) -> None:
        """Initialization Mode: each calculated output reads as the parameter it copies."""
        for output, parameter in self._initial_from.items():
            setattr(self, output, getattr(self, parameter))

    get_real = _getter(Real, float)
    get_integer = _getter(Integer, int)
    get_boolean = _getter(Boolean, bool)
    get_string = _getter(String, str)
    set_real = _setter(Real)
    set_integer = _setter(Integer)
    set_boolean = _setter(Boolean)
    set_string = _setter(String)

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
        self.model = decode_state(model["model"], MODELS_PACKAGE)
        super()._set_fmu_state(state)
