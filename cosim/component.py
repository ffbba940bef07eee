"""One FMU instance as the master sees it (``cosim.interface``'s Component, for FMUs): value
references grouped by type, the FMI logger, and the instance's life cycle (instantiate,
initialize, step, reset for reuse, free); and what an FMU is as a kind of box (``FMU``).

This is where the master runs FMPy (its public API: ``FMU2Slave``/``FMU3Slave`` and the ctypes
functions on their ``dll``); ``cosim.fmufile`` reads the model description. FMI 2.0 and FMI 3.0
co-simulation FMUs are both instances of this class; where the standards differ, ``self.fmi``
(2 or 3) chooses the call."""

from __future__ import annotations

import array
import contextlib
import ctypes
import itertools
import shutil
import weakref
from pathlib import Path

from fmpy import fmi2, fmi3
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.archive import extract
from cosim.digests import sha256_file
from cosim.errors import ConfigError, FMIStatusError
from cosim.fmufile import binary_member, check_binary
from cosim.interface import Component, Kind, ValueBlock

_CALLBACKS: list = []


# FMPy's C proxy formats the variadic message, but it holds one logger per process; so every
# instance passes its own componentEnvironment token and this one logger routes by it.
_ROUTES: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_TOKENS = itertools.count(1)


def _route(env, instance, status, category, message) -> None:
    component = _ROUTES.get(env or 0)
    if component is not None:  # pythonfmu may log after its instance is gone
        component.logged(status, category.decode(errors="replace") if category else "",
                         message.decode(errors="replace") if message else "")


_LOGGER = fmi2.fmi2CallbackLoggerTYPE(_route)  # referenced for the whole process


class FMUKind(Kind):
    """An FMU file (``fmu: PATH``), run through its binary."""

    name = "fmu"
    exportable = True

    def reference(self, spec) -> str:
        return str(spec.fmu)

    def label(self, spec) -> str:
        return spec.fmu.name

    def runs_as(self, spec) -> str:
        return f"FMI {spec.model.fmiVersion}"

    def code(self, spec) -> str:
        return str(spec.origin or spec.fmu)

    def origin(self, spec) -> str:
        return spec.origin or str(Path(spec.fmu).resolve())

    def digest(self, spec) -> str:
        return sha256_file(spec.fmu)

    def pool_key(self, spec) -> tuple | None:
        """The file, its modification time and size (a rebuilt FMU gets new instances)."""
        path = Path(spec.fmu).resolve()
        try:
            st = path.stat()
        except OSError:
            return None
        return str(path), st.st_mtime_ns, st.st_size, spec.name

    def instance(self, spec, folder: Path) -> FMUComponent:
        """The FMU extracted into ``folder`` (after its binary for this platform is found
        there), unless another instance of it extracted it there already."""
        if not folder.exists():
            where = f"component {spec.name}"
            check_binary(Path(spec.fmu), spec.model, where)
            try:
                extract(Path(spec.fmu), folder, where, inside=folder.parent)
            except BaseException:
                shutil.rmtree(folder, ignore_errors=True)  # ours, and not fit for use
                raise
        return FMUComponent(spec, str(folder))


FMU = FMUKind()


class FMUComponent(Component):
    """One FMU instance with value references grouped by type."""

    _SET = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
            "Boolean": "setBoolean", "String": "setString"}

    def __init__(self, spec, unzipdir: str) -> None:
        """``unzipdir``: where the FMU is already extracted (``cosim.archive.extract``)."""
        super().__init__(spec)
        md = spec.model
        self.unzipdir = unzipdir
        self.fmi = 3 if str(md.fmiVersion).startswith("3") else 2
        slave = FMU3Slave if self.fmi == 3 else FMU2Slave
        try:  # FMPy loads the shared library here
            self.fmu = slave(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=spec.name)
        except Exception as exc:  # noqa: BLE001 - FMPy raises plain Exceptions
            platform, member = binary_member(md)
            said = str(exc).strip().rsplit(": ", 1)[-1] if str(exc).strip() else \
                type(exc).__name__  # the loader's reason, after FMPy's paths
            raise ConfigError(f"component {spec.name}: {Path(str(spec.fmu)).name}'s binary "
                              f"{member} cannot be loaded on {platform} ({said[-160:]}); "
                              f"rebuild the FMU for {platform}") from None
        self.holds_gil = runs_in_this_interpreter(md)
        self._terminate_requested = False  # FMI 3: doStep's terminateSimulation
        self.stop_wording = ("asked to stop (fmi3DoStep's terminateSimulation)" if self.fmi == 3
                             else "asked to stop (fmi2Discard with fmi2Terminated)")
        self._token = next(_TOKENS)
        _ROUTES[self._token] = self

    def block(self, names: list[str]) -> FMUValueBlock:
        return FMUValueBlock(self, names)

    def _bind_step(self) -> None:
        """``step(t, h)``, this instance's fmi2DoStep with its handle bound (and
        noSetFMUStatePriorToCurrentPoint true: the master never sets an earlier state back
        while it runs), an instance attribute so the loop's call goes straight to it. Its
        arguments are ctypes objects made once, the times written into them (half the cost
        of ctypes converting four arguments, ``_unconverted``). For FMI 3 it returns
        fmi3Discard when the FMU set terminateSimulation (so the loop asks
        ``asked_to_stop``, as for FMI 2)."""
        handle = ctypes.c_void_p(self.fmu.component)
        t_now, h_now = ctypes.c_double(), ctypes.c_double()
        if self.fmi == 2:
            do_step = _unconverted(self.fmu.dll.fmi2DoStep, self.holds_gil)
            true = fmi2.fmi2Boolean(1)

            def step(t: float, h: float) -> int:
                t_now.value, h_now.value = t, h
                return do_step(handle, t_now, h_now, true)

            self.step = step
            return
        do_step3 = _unconverted(self.fmu.dll.fmi3DoStep, self.holds_gil)
        event, stop, early = fmi3.fmi3Boolean(), fmi3.fmi3Boolean(), fmi3.fmi3Boolean()
        last = fmi3.fmi3Float64()
        after = (fmi3.fmi3Boolean(True), ctypes.byref(event), ctypes.byref(stop),
                 ctypes.byref(early), ctypes.byref(last))

        def step3(t: float, h: float) -> int:
            stop.value = False  # an FMU that leaves it unwritten has not asked
            t_now.value, h_now.value = t, h
            status = do_step3(handle, t_now, h_now, *after)
            if stop.value and status <= 2:
                self._terminate_requested = True
                return 2
            return status

        self.step = step3

    def step_error(self, status: int) -> Exception:
        return FMIStatusError(f"fmi{self.fmi}DoStep", status)

    def save_state(self) -> bytes:
        """The instance's whole state, serialized (fmi2GetFMUstate + fmi2SerializeFMUstate,
        or their FMI 3 twins)."""
        f = self.fmu
        get, ser, free = ((f.getFMUstate, f.serializeFMUstate, f.freeFMUstate) if self.fmi == 2
                          else (f.getFMUState, f.serializeFMUState, f.freeFMUState))
        state = get()
        try:
            return bytes(ser(state))
        finally:
            free(state)

    def load_state(self, blob: bytes) -> None:
        """Restore a state from ``save_state`` (fmi2DeSerializeFMUstate + fmi2SetFMUstate)."""
        f = self.fmu
        des, put, free = ((f.deSerializeFMUstate, f.setFMUstate, f.freeFMUstate)
                          if self.fmi == 2 else
                          (f.deserializeFMUState, f.setFMUState, f.freeFMUState))
        state = des(blob)
        try:
            put(state)
        finally:
            free(state)

    def asked_to_stop(self) -> bool:
        """After fmi2Discard: fmi2GetBooleanStatus(fmi2Terminated) (FMI 2.0, 4.2.3); FMI 3:
        doStep's terminateSimulation. An FMU that cannot answer has not asked."""
        if self.fmi == 3:
            return self._terminate_requested
        try:
            return self.fmu.getBooleanStatus(fmi2.fmi2Terminated)
        except Exception:  # noqa: BLE001 - fmi2Discard/fmi2Error here: no answer
            return False

    def set(self, values: dict[str, object]) -> None:
        for typ, (vrs, vals) in self.by_type(values).items():
            setter = self._SET[typ] if self.fmi == 2 else f"set{_FMI3_TYPE.get(typ, typ)}"
            getattr(self.fmu, setter)(vrs, vals)

    def instantiate(self) -> None:
        if self.fmi == 3:
            # FMI 3 messages come formatted (no variadic arguments): one callback per instance.
            def log3(env, status, category, message) -> None:
                self.logged(int(status), category.decode(errors="replace") if category else "",
                            message.decode(errors="replace") if message else "")

            self._log3 = log3  # FMPy keeps the ctypes wrapper; this keeps the function
            self.fmu.instantiate(visible=False, loggingOn=True, logMessage=log3)
            self._bind_step()
            self.instantiated = True
            return
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = _LOGGER
        callbacks.componentEnvironment = self._token
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        try:  # FMPy's C proxy formats the variadic message before it reaches Python
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:  # noqa: BLE001 - without the proxy, messages are raw format strings
            pass
        # pythonfmu may call a logger after the instance that registered it is gone, so the
        # callbacks are never freed (a few hundred bytes per instantiation).
        _CALLBACKS.append(callbacks)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self._bind_step()
        self.instantiated = True

    def enter_initialization(self, t0: float, stop: float, parameters: dict[str, object],
                             tolerance: float | None = None) -> None:
        """Instantiate if needed, fmi2SetupExperiment (or fmi3EnterInitializationMode's own
        times), fmi2EnterInitializationMode and the start values."""
        if not self.instantiated:
            self.instantiate()
        if self.fmi == 3:
            self.fmu.enterInitializationMode(tolerance=tolerance, startTime=t0, stopTime=stop)
        else:
            self.fmu.setupExperiment(tolerance=tolerance, startTime=t0, stopTime=stop)
            self.fmu.enterInitializationMode()
        if parameters:
            self.set(parameters)

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def reset(self) -> bool:
        """fmi2Reset for the next run; False if the instance is not fit for reuse."""
        if not self.instantiated or self.worst_status >= 3:
            return False
        try:
            self.fmu.reset()
        except Exception:  # noqa: BLE001 - an FMU that cannot reset is freed instead
            self.worst_status = max(self.worst_status, 3)
            return False
        self._reset_record()
        self._terminate_requested = False
        return True

    def free(self) -> None:
        """End the instance as FMI 2.0 allows after its worst status: fmi2Terminate only if
        nothing failed, no call at all after fmi2Fatal (the instance is corrupted)."""
        if self.instantiated:
            if self.worst_status < 3:
                with contextlib.suppress(Exception):
                    self.fmu.terminate()
            if self.worst_status < 4:
                self.fmu.freeInstance()
            self.instantiated = False
            self.__dict__.pop("step", None)  # its handle is gone


_CTYPES = {"Real": fmi2.fmi2Real, "Integer": fmi2.fmi2Integer, "Enumeration": fmi2.fmi2Integer,
           "Boolean": fmi2.fmi2Boolean}
_FMI_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String"}
# FMI 3: every type keeps its own name and C type (Enumerations travel as Int64).
_CTYPES3 = {t: getattr(fmi3, f"fmi3{t}") for t in (
    "Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
    "UInt64", "Boolean")}
_FMI3_TYPE = {**{t: t for t in _CTYPES3}, "Enumeration": "Int64", "String": "String"}
# The array module's type code of each C type it shares (not bool).
_CODES = {ctypes.c_double: "d", ctypes.c_float: "f", ctypes.c_int8: "b", ctypes.c_uint8: "B",
          ctypes.c_int16: "h", ctypes.c_uint16: "H", ctypes.c_int32: "i", ctypes.c_uint32: "I",
          ctypes.c_int64: "q", ctypes.c_uint64: "Q"}


def _buffer(c_type, n: int) -> tuple:
    """(a ctypes array of n values, a function that reads them as a list). Where the array
    module has the C type, the ctypes array is a view of an array.array, whose tolist reads
    a third faster than slicing the ctypes array (which looks its type up twice and then
    converts value by value)."""
    code = _CODES.get(c_type)
    if code is None or array.array(code).itemsize != ctypes.sizeof(c_type):
        buf = (c_type * n)()
        return buf, lambda: buf[:]
    values = array.array(code, bytes(n * ctypes.sizeof(c_type)))
    return (c_type * n).from_buffer(values), values.tolist


class FMUValueBlock(ValueBlock):
    """A fixed list of one FMU's variables, read or written with one FMI call per type.

    The value references and value buffers are ctypes arrays allocated once, and the calls go
    straight to the FMU's C functions (fmpy's checked wrappers allocate both on every call).
    ``names`` is reordered so that each type is contiguous; ``groups`` gives each type's slice.
    """

    def __init__(self, comp: FMUComponent, names: list[str]) -> None:
        self.comp = comp
        fmi3_ = comp.fmi == 3
        of = _FMI3_TYPE if fmi3_ else _FMI_TYPE
        types = [*_CTYPES3, "String"] if fmi3_ else ["Real", "Integer", "Boolean", "String"]
        self.names = sorted(names, key=lambda n: types.index(of[comp.vars[n].type]))
        self.groups = []
        self._prefix, self._extra = ("fmi3", True) if fmi3_ else ("fmi2", False)
        c_types = _CTYPES3 if fmi3_ else _CTYPES
        self._arrays = []  # per group: (value references, their count, value buffer)
        self._reads = []  # per group: its buffer's values as a list
        start = 0
        for typ in types:
            group = [n for n in self.names if of[comp.vars[n].type] == typ]
            if not group:
                continue
            vrs = (fmi2.fmi2ValueReference * len(group))(
                *[comp.vars[n].valueReference for n in group])
            if typ == "String":
                buf = [None] * len(group)
                read = buf.copy
            else:
                buf, read = _buffer(c_types[typ], len(group))
            self.groups.append((typ, start, start + len(group)))
            self._arrays.append((vrs, ctypes.c_size_t(len(group)), buf))
            self._reads.append(read)
            start += len(group)
        self.size = start

    def bind(self) -> None:
        """Look up the instance's C functions (after instantiation, once per run)."""
        fmu = self.comp.fmu
        handle = ctypes.c_void_p(fmu.component)

        def call(verb: str, typ: str):
            if typ == "String":  # through FMPy: char pointers in and out
                return (_get_strings if verb == "Get" else _set_strings)(fmu)
            # FMPy has set these ctypes functions' argtypes on its dll (its public attribute).
            fn = _unconverted(getattr(fmu.dll, f"{self._prefix}{verb}{typ}"), self.comp.holds_gil)
            return _with_count(fn) if self._extra else fn  # FMI 3: also the count of values

        # Per group: (the C function, its arguments, its values' reader or buffer, its
        # slice, its name).
        self._gets = [(call("Get", t), (handle, *arrays), read, a, b, f"{self._prefix}Get{t}")
                      for (t, a, b), arrays, read in zip(self.groups, self._arrays,
                                                          self._reads, strict=True)]
        self._sets = [(call("Set", t), (handle, *arrays), arrays[2], a, b,
                       f"{self._prefix}Set{t}")
                      for (t, a, b), arrays in zip(self.groups, self._arrays, strict=True)]
        self.forget()

    def wrap_calls(self, wrap) -> None:
        """Pass every C function this block calls through ``wrap`` (a timer, say)."""
        self._gets = [(wrap(f), *rest) for f, *rest in self._gets]
        self._sets = [(wrap(f), *rest) for f, *rest in self._sets]

    def get_into(self, store: list, base: int) -> None:
        """store[base : base + size] = the current values, in ``names`` order."""
        for get, args, read, a, b, what in self._gets:
            status = get(*args)
            if status > 1:
                raise FMIStatusError(what, status)
            store[base + a: base + b] = read()  # a list at once: 4 x faster than the array

    def forget(self) -> None:
        """Forget what was set last (after anything else set these variables)."""
        self._last = [None] * len(self.groups)

    def set_values(self, values) -> bool:
        """Set the variables to ``values`` (a sequence in ``names`` order).

        A type group whose values equal the ones this block set last is skipped: an FMU keeps
        an input's value until it is set again (FMI 2.0), and the discrete inputs (EI, mode,
        valid) rarely change, so this saves most of their calls.
        """
        called = False
        last = self._last
        for i, (put, args, buf, a, b, what) in enumerate(self._sets):
            group = values[a:b]
            if group == last[i]:
                continue
            last[i] = group
            called = True
            buf[:] = group
            status = put(*args)
            if status > 1:
                raise FMIStatusError(what, status)
        return called


def _get_strings(fmu):
    """An fmi2GetString called like the other getters, its values put in ``buf``, a list."""
    def get(handle, vrs, n, buf):
        buf[:] = [v.decode() if isinstance(v, bytes) else v for v in fmu.getString(list(vrs))]
        return 0
    return get


def _set_strings(fmu):
    def put(handle, vrs, n, buf):
        fmu.setString(list(vrs), list(buf))
        return 0
    return put


def _unconverted(fn, hold_gil: bool = False):
    """The same C function, called without ctypes' per-argument conversion (``argtypes``,
    0.4 us of a 0.7 us call): every argument is already a ctypes object of its C type (the
    instance a c_void_p, the references and values arrays, the count a c_size_t), which
    ctypes passes as it is. The result is the status, a C int, as FMPy declares it.

    ``hold_gil``: call it without releasing the GIL (``runs_in_this_interpreter``)."""
    kind = _HOLDING_GIL if hold_gil else type(fn)
    bare = kind(ctypes.cast(fn, ctypes.c_void_p).value)
    bare.restype = fn.restype
    return bare


# A prototype with no declared arguments, so its calls convert none, like a CDLL function.
_HOLDING_GIL = ctypes.PYFUNCTYPE(ctypes.c_int)


def runs_in_this_interpreter(md) -> bool:
    """Whether the FMU's code is Python run by this process's interpreter: PythonFMU's
    binaries take the GIL at the start of every call (``PyGILState_Ensure``). ctypes releases
    the GIL around a call, so each call would hand it over twice; held, Ensure only counts.
    Any other FMU is called with the GIL released, so that a slow or blocking call never
    holds up this process's other threads (the live page's server)."""
    return str(getattr(md, "generationTool", "") or "").startswith(("PythonFMU ", "PythonFMU3 "))


def _with_count(fn):
    """An FMI 3 getter or setter called like FMI 2's: (instance, vrs, nvr, values)."""
    def call(handle, vrs, n, values):
        return fn(handle, vrs, n, values, n)
    return call
