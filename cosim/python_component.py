"""A box of the system run in-process: a pythonfmu-style slave class, driven directly.

A system file names it as ``python: package.module:Class`` (imported from ``sys.path``, as
mosaik's ``python:`` simulators are) or ``python: path/to/file.py:Class`` (a file relative to
the system file, imported under a name of its own). The class must derive from pythonfmu's
``Fmi2Slave``: the master then calls what pythonfmu's export library calls for an FMU built
from it (the constructor with ``instance_name`` and ``resources``, ``setup_experiment``,
``enter_initialization_mode``, ``exit_initialization_mode``, ``do_step``, ``get_*``/``set_*``,
``_get_fmu_state``/``_set_fmu_state``, ``terminate``), and maps their outcomes to FMI statuses
the same way: ``do_step`` returning False is fmi2Discard with fmi2Terminated set, and an
exception is fmi2Fatal with the exception logged. So the class gives the same results in-process
as the FMU that ``pythonfmu build`` makes of it, without the FMI round trip. Its failures are
told in its own words, not FMI's: the method that raised, what it raised, and the file and
line it raised at.

Its model description is the one the FMU would carry: the class's own ``to_xml()``, read and
validated by FMPy. It declares state support only if the class overrides ``_get_fmu_state``
(pythonfmu's default saves the registered variables only, not a model's internal state).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import io
import numbers
import sys
import traceback
import zipfile
from pathlib import Path
from xml.etree.ElementTree import tostring

from cosim.digests import sources_digest
from cosim.errors import ConfigError, Interrupted, brief, exhausted, reason
from cosim.interface import Component, Kind, ValueBlock

_CONVERT = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool, "String": str}


def _only(kind: type, cast):
    """A converter that takes only ``kind`` (a str or a None is a wrong value, not a 0)."""
    def convert(v):
        if not isinstance(v, kind) or isinstance(v, str | bytes) or v is None:
            raise TypeError(f"not a {kind.__name__}")
        return cast(v)
    return convert


# What a value looks like after the FMI round trip (an fmi2Boolean is an int); a value of
# another type is the slave's error, as the C API of pythonfmu's export library refuses it.
_READ = {"Real": _only(numbers.Real, float), "Integer": _only(numbers.Integral, int),
         "Enumeration": _only(numbers.Integral, int),
         "Boolean": _only(object, lambda v: int(bool(v))),  # numpy's bool_ too
         "String": _only(str, str)}
_GET = {"Real": "get_real", "Integer": "get_integer", "Enumeration": "get_integer",
        "Boolean": "get_boolean", "String": "get_string"}
_SET = {"Real": "set_real", "Integer": "set_integer", "Enumeration": "set_integer",
        "Boolean": "set_boolean", "String": "set_string"}
_TYPES = ("Real", "Integer", "Enumeration", "Boolean", "String")


def _slave_base():
    from pythonfmu import Fmi2Slave

    return Fmi2Slave


def load_class(ref: str, base_dir: Path, where: str) -> tuple[type, Path | None]:
    """The class that ``module:Class`` names, and the file it came from (for digests). The
    file is located and read first without running it (``cosim.python_source``), so a
    reference that cannot be a component is refused before any of its code runs."""
    from cosim.python_source import locate, split

    module_name, class_name = split(ref, where)
    path = locate(ref, base_dir, where)
    if module_name.endswith(".py"):
        module = _module_from_file(path, where)
    else:
        module = importlib.import_module(module_name)
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type) or not issubclass(cls, _slave_base()):
        raise ConfigError(f"{where}: python: {brief(ref)} is not a class derived from "
                          "pythonfmu's Fmi2Slave")
    source = getattr(module, "__file__", None)
    return cls, Path(source) if source else None


def _module_from_file(path: Path, where: str):
    if not path.is_file():
        raise ConfigError(f"{where}: python: {path} not found (the path is relative to the "
                          "system file)")
    name = f"cosim_component_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def model_description(cls: type, instance_name: str, where: str):
    """The class's own model description (``to_xml``), read and validated by FMPy."""
    from fmpy import read_model_description

    options = {}
    if _keeps_state(cls):
        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
    try:
        slave = cls(instance_name=instance_name, resources=None)
        xml = tostring(slave.to_xml(options), encoding="utf-8")
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the class's own failure: bad input
        raise ConfigError(f"{where}: python: {cls.__name__} cannot describe its variables: "
                          f"{_said(exc)}") from None
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        z.writestr("modelDescription.xml", xml)
    buffer.seek(0)
    try:
        return read_model_description(buffer, validate=True)
    except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
        if exhausted(exc) is not None:
            raise exhausted(exc) from None  # this process's limit, not the class's fault
        raise ConfigError(f"{where}: the model description of python: {cls.__name__} is "
                          f"invalid: {reason(exc)}") from None


def _said(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:300]}" if text else type(exc).__name__


def source_files(path: Path) -> list[Path]:
    """The module file and every file it imports, directly or not, that is not installed
    (the standard library and site-packages are versions, not sources): what a python:
    component's results depend on, for a checkpoint's fingerprint."""
    import ast
    import sysconfig

    from cosim.python_source import origin, parse

    installed = {Path(sysconfig.get_paths()[k]).resolve() for k in ("stdlib", "purelib",
                                                                    "platlib")}
    seen, todo = {path.resolve()}, [path.resolve()]
    while todo:
        tree = parse(todo.pop(), "python: source files")
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
                     if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                     else [])
            for name in names:
                found = origin(name)
                if found and found not in seen and not any(
                        found.is_relative_to(root) for root in installed):
                    seen.add(found)
                    todo.append(found)
    return sorted(seen)


def raised_at(exc: BaseException) -> str:
    """'my_esc.py line 42 (in do_step)': the innermost frame of the traceback in a file that
    is not installed (the component's own code, not numpy's), else the innermost."""
    import sysconfig

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "an unknown place"
    installed = tuple(str(Path(sysconfig.get_paths()[k]).resolve())
                      for k in ("stdlib", "purelib", "platlib"))
    own = [f for f in frames if not str(Path(f.filename).resolve()).startswith(installed)]
    f = (own or frames)[-1]
    return f"{f.filename} line {f.lineno} (in {f.name})"


def _keeps_state(cls: type) -> bool:
    return cls._get_fmu_state is not _slave_base()._get_fmu_state


class PythonKind(Kind):
    """A pythonfmu-style class (``python: module:Class``), run in this process."""

    name = "python"

    def reference(self, spec) -> str:
        return spec.python

    def label(self, spec) -> str:
        return f"python:{spec.python}"

    def runs_as(self, spec) -> str:
        return "in-process"

    def code(self, spec) -> str:
        return f"{spec.source} (python:)"

    def origin(self, spec) -> str:
        return f"python:{spec.python}"

    def sources(self, spec) -> list[Path]:
        """Its module and every module of the project it imports."""
        return [] if spec.source is None else source_files(spec.source)

    def digest(self, spec) -> str | None:
        return None if spec.source is None else sources_digest(self.sources(spec))

    def pool_key(self, spec) -> tuple:
        return f"python:{spec.python}", id(spec.python_class), spec.name

    def instance(self, spec, folder: Path) -> PythonComponent:
        return PythonComponent(spec)  # a class of this process: no files


PYTHON = PythonKind()


class PythonComponent(Component):
    """A pythonfmu-style slave class, instantiated and stepped in this process."""

    stop_wording = "asked to stop (do_step returned False)"

    def __init__(self, spec) -> None:
        super().__init__(spec)
        self.cls = spec.python_class
        self.slave = None
        self._stop = False
        self._failure = "do_step failed"  # what the last failed step raised

    # --- calls, with pythonfmu's export library's outcomes ------------------------------------
    # Whatever a slave raises is its failure, SystemExit and KeyboardInterrupt included (as
    # the FMU's C code would catch them); only the program's own signal (``Interrupted``)
    # goes through, so that Ctrl-C and SIGTERM still end a run whose component hangs.
    def _run(self, what: str, fn):
        """``fn()``, a call of the class's method ``what``."""
        try:
            result = fn()
        except Interrupted:
            raise
        except BaseException as exc:
            raise _FatalError(self.fatal(what, exc)) from exc
        self._drain()
        return result

    def fatal(self, what: str, exc: BaseException, said: str | None = None) -> str:
        """An exception in the class's method ``what``: fmi2Fatal, as pythonfmu's export
        library has it, logged as 'do_step raised ValueError(...) at FILE line N (in FN)' (or
        ``said``, what is wrong with a value it returned) and, in the log sink only
        (fmu.log), with its whole traceback. Returns the logged line."""
        self._drain()
        text = said or f"{what} raised {exc!r} at {raised_at(exc)}"
        self.logged(4, "logStatusFatal", text)
        if self.log_sink is not None:
            self.log_sink(self.name, 4, "logStatusFatal", "".join(
                traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip())
        self.worst_status = 4
        return text

    def _drain(self) -> None:
        queue = getattr(self.slave, "log_queue", None)
        while queue:
            msg = queue.pop(0)
            self.logged(int(getattr(msg.status, "value", msg.status)), msg.category or "",
                        str(msg.msg))

    def instantiate(self) -> None:
        self.slave = self._run(f"{self.cls.__name__}()", lambda: self.cls(
            instance_name=self.name, resources=None, visible=False))
        self._bind_step()
        self.instantiated = True

    def enter_initialization(self, t0: float, stop: float, parameters: dict[str, object],
                             tolerance: float | None = None) -> None:
        if not self.instantiated:
            self.instantiate()
        self._run("setup_experiment", lambda: self.slave.setup_experiment(t0, stop, tolerance))
        self._run("enter_initialization_mode", self.slave.enter_initialization_mode)
        if parameters:
            self.set(parameters)

    def exit_initialization(self) -> None:
        self._run("exit_initialization_mode", self.slave.exit_initialization_mode)

    def block(self, names: list[str]) -> PythonValueBlock:
        return PythonValueBlock(self, names)

    def _bind_step(self) -> None:
        """``step(t, h)``, this slave's do_step with pythonfmu's outcomes (False: discard,
        asking to stop; an exception: fatal), bound to the instance."""
        slave = self.slave
        do_step = slave.do_step

        def step(t: float, h: float) -> int:
            try:
                ok = do_step(t, h)
            except Interrupted:
                raise
            except BaseException as exc:
                self._failure = self.fatal("do_step", exc)
                return 4
            if slave.log_queue:
                self._drain()
            if ok:
                return 0
            self._stop = True
            return 2

        _CALLS.add(step.__code__)
        self.step = step

    def step_error(self, status: int) -> Exception:
        return _FatalError(self._failure)

    def asked_to_stop(self) -> bool:
        return self._stop

    def set(self, values: dict[str, object]) -> None:
        for typ, (vrs, vals) in self.by_type(values).items():
            vals = [_CONVERT[typ](x) for x in vals]
            self._run(_SET[typ], lambda t=typ, r=vrs, x=vals: getattr(self.slave, _SET[t])(r, x))

    def save_state(self) -> bytes:
        if not _keeps_state(self.cls):
            raise _FatalError(f"{self.cls.__name__} has no _get_fmu_state of its own: its "
                              "state cannot be saved")
        state = self._run("_get_fmu_state", self.slave._get_fmu_state)
        return self._run("_fmu_state_to_bytes", lambda: self.cls._fmu_state_to_bytes(state))

    def load_state(self, blob: bytes) -> None:
        state = self._run("_fmu_state_from_bytes",
                          lambda: self.cls._fmu_state_from_bytes(blob))
        self._run("_set_fmu_state", lambda: self.slave._set_fmu_state(state))

    def reset(self) -> bool:
        """fmi2Reset as pythonfmu does it: a new instance of the class."""
        if not self.instantiated or self.worst_status >= 3:
            return False
        try:
            self.instantiate()
        except _FatalError:
            return False
        self._reset_record()
        self._stop = False
        return True

    def free(self) -> None:
        if self.instantiated and self.worst_status < 3:
            with contextlib.suppress(_FatalError):
                self._run("terminate", self.slave.terminate)
        self.slave, self.instantiated = None, False
        self.__dict__.pop("step", None)


_CALLS: set = set()  # code objects of the calls into a slave (``in_call``)


def in_call(frame) -> bool:
    """Whether ``frame`` (a signal handler's) is inside a call into an in-process component:
    there an ``Interrupted`` can be raised without landing in the master's own code."""
    while frame is not None:
        if frame.f_code in _CALLS:
            return True
        frame = frame.f_back
    return False


class _MisreadError(Exception):
    """A get call returned the wrong number of values."""


def _misconverted(block, get: str, values, a: int, b: int) -> str | None:
    """'get_real returned 'abc' (a str) for y, a Real', if a value is of the wrong type."""
    for name, value in zip(block.names[a:b], values if isinstance(values, list | tuple)
                           else (), strict=False):
        typ = block.comp.vars[name].type
        try:
            _READ[typ](value)
        except Exception:  # noqa: BLE001 - any failure to convert is the wrong type
            return (f"{get} returned {brief(value, 40)} (a {type(value).__name__}) "
                    f"for {name}, a {typ}")
    return None


class _FatalError(RuntimeError):
    """A slave method raised, or returned what it may not: fmi2Fatal, as pythonfmu's export
    library has it; the message says what happened, in the class's words."""

    status = 4


class PythonValueBlock(ValueBlock):
    """One ``get_*``/``set_*`` call per type, values converted as the FMI round trip would."""

    def __init__(self, comp: PythonComponent, names: list[str]) -> None:
        self.comp = comp
        kinds = {n: comp.vars[n].type for n in names}
        self.names = sorted(names, key=lambda n: _TYPES.index(kinds[n]))
        self.groups = []
        self._vrs = []  # per group: its value references
        start = 0
        for typ in _TYPES:
            group = [n for n in self.names if kinds[n] == typ]
            if group:
                self.groups.append((typ, start, start + len(group)))
                self._vrs.append([comp.vars[n].valueReference for n in group])
                start += len(group)
        self.size = start
        self._last: list = []

    def bind(self) -> None:
        slave = self.comp.slave
        self._get = [(getattr(slave, _GET[t]), vrs, _READ[t], a, b, _GET[t])
                     for (t, a, b), vrs in zip(self.groups, self._vrs, strict=True)]
        self._put = [(getattr(slave, _SET[t]), vrs, _CONVERT[t], a, b, _SET[t])
                     for (t, a, b), vrs in zip(self.groups, self._vrs, strict=True)]
        self.forget()

    def wrap_calls(self, wrap) -> None:
        self._get = [(wrap(f), *rest) for f, *rest in self._get]
        self._put = [(wrap(f), *rest) for f, *rest in self._put]

    def get_into(self, store: list, base: int) -> None:
        for get, vrs, convert, a, b, what in self._get:
            values = None  # what get returned, if it returned
            try:
                values = get(vrs)
                if len(values) != b - a:
                    raise _MisreadError(f"{len(values)} values for the {b - a} variables "
                                        f"{', '.join(self.names[a:b][:4])}")
                values = [convert(v) for v in values]
            except Interrupted:
                raise
            except _MisreadError as exc:
                text = f"{what} returned {exc}"
                self.comp.logged(4, "logStatusFatal", text)
                raise _FatalError(text) from None
            except BaseException as exc:  # noqa: BLE001 - the slave's failure, as in _run
                said = _misconverted(self, what, values, a, b)
                raise _FatalError(self.comp.fatal(what, exc, said)) from exc
            store[base + a: base + b] = values

    def forget(self) -> None:
        self._last = [None] * len(self.groups)

    def set_values(self, values) -> bool:
        called = False
        for i, (put, vrs, convert, a, b, what) in enumerate(self._put):
            group = values[a:b]
            if group == self._last[i]:
                continue
            self._last[i] = group
            called = True
            try:
                put(vrs, [convert(v) for v in group])
            except Interrupted:
                raise
            except BaseException as exc:
                raise _FatalError(self.comp.fatal(what, exc)) from exc
        return called


_CALLS.update({PythonComponent._run.__code__, PythonValueBlock.get_into.__code__,
               PythonValueBlock.set_values.__code__})
