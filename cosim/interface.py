"""The one interface the execution drives, whatever runs a box of the system.

A component is either an FMU (``cosim.component.FMUComponent``, ctypes calls into the FMU's
binary) or a Python class run in-process (``cosim.python_component.PythonComponent``, a
pythonfmu-style slave driven directly), like libcosim's ``slave`` interface. Both describe
their variables with the same model description (FMPy's ``ModelDescription``), speak FMI 2.0's
statuses (0 ok, 1 warning, 2 discard, 3 error, 4 fatal) and have the same life cycle:

    instantiate -> enter_initialization -> (set/get) -> exit_initialization
    -> step(t, h) ... -> [save_state / load_state] -> reset | free

Values move through ``ValueBlock``s: a fixed list of the component's variables read into or
written from the execution's flat value store with as few calls as the component allows.

What a box is apart from its instances (how it is named, what a checkpoint's fingerprint
covers, whether an export can hold it, how an instance is made) is its ``Kind``: each
``ComponentSpec`` carries one (``spec.kind``), so no other module asks which kind it is.
"""

from __future__ import annotations

import collections
from pathlib import Path

LOG_KEPT = 1000  # messages kept per instance, the latest (a chatty FMU cannot fill memory)
MESSAGES_KEPT = 100  # discard, error and fatal messages kept for failure reasons, the latest
MAX_KEPT_CHARS = 2000  # of one message, in memory (fmu.log keeps more)
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")


class ValueBlock:
    """A fixed list of one component's variables (``names``, reordered so that each type is
    contiguous); ``groups`` holds (type, start, stop) per type: ``names[start:stop]``."""

    names: list[str]
    groups: list[tuple]
    size: int

    def bind(self) -> None:
        """Get ready for calls (after instantiation, once per run)."""

    def wrap_calls(self, wrap) -> None:
        """Pass every call this block makes through ``wrap`` (a timer, say)."""

    def get_into(self, store: list, base: int) -> None:
        """store[base : base + size] = the current values, in ``names`` order."""
        raise NotImplementedError

    def set_values(self, values) -> bool:
        """Set the variables to ``values`` (a sequence in ``names`` order); False if every
        value equals what this block set last, so no call was made."""
        raise NotImplementedError

    def forget(self) -> None:
        """Forget what was set last (after anything else set these variables)."""


class Component:
    """One instance of a box: its variables, its messages and its worst status so far.

    Subclasses implement the life cycle; this class keeps what the execution reads of any of
    them (messages for failure reasons, the log sink, the worst status)."""

    # How the end a component asked for is named in the run's summary.
    stop_wording = "asked to stop"

    def __init__(self, spec) -> None:
        self.name = spec.name
        self.spec = spec
        self.vars = {v.name: v for v in spec.model.modelVariables}
        self.instantiated = False
        # discard, error and fatal messages, for failure reasons (bounded, like ``log``)
        self.messages: collections.deque = collections.deque(maxlen=MESSAGES_KEPT)
        self.log: collections.deque = collections.deque(maxlen=LOG_KEPT)  # (status, cat, text)
        self.log_sink = None  # called with (instance, status, category, text) for each message
        self.worst_status = 0  # the worst status a call returned (2 discard .. 4 fatal)
        self.pool_key: tuple | None = None  # set by an InstancePool

    def call(self, fn):
        """Run a call, remembering how badly it failed."""
        try:
            return fn()
        except Exception as exc:
            self.worst_status = max(self.worst_status, int(getattr(exc, "status", 3) or 3))
            raise

    def logged(self, status: int, category: str, text: str) -> None:
        """One message from the component's logger."""
        text = " - ".join(line.strip() for line in text.splitlines() if line.strip())
        kept = text if len(text) <= MAX_KEPT_CHARS else \
            f"{text[:MAX_KEPT_CHARS]} ... ({len(text)} characters)"
        self.log.append((status, category, kept))
        if status >= 2:
            self.messages.append(kept)
        if self.log_sink is not None:
            self.log_sink(self.name, status, category, text)

    def last_messages(self, count: int = 3, besides: str = "") -> str | None:
        """The last ``count`` distinct discard/error/fatal messages, oldest first, leaving out
        those ``besides`` already says: an FMU's own reason and the wrapper's report of it
        often come as two."""
        recent: list[str] = []
        for text in reversed(self.messages):
            if text not in recent and text not in besides:
                recent.insert(0, text)
            if len(recent) == count:
                break
        return " | ".join(recent) if recent else None

    def last_message(self) -> str | None:
        return self.messages[-1] if self.messages else None

    # --- the life cycle, implemented by each kind of component ---------------------------------
    def instantiate(self) -> None:
        raise NotImplementedError

    def enter_initialization(self, t0: float, stop: float, parameters: dict[str, object],
                             tolerance: float | None = None) -> None:
        """Instantiate if needed, set up the experiment, enter Initialization Mode and set the
        start values: the instance is left in Initialization Mode."""
        raise NotImplementedError

    def exit_initialization(self) -> None:
        raise NotImplementedError

    def initialize(self, t0: float, stop: float, parameters: dict[str, object],
                   tolerance: float | None = None) -> None:
        """Instantiate (unless a pool handed over a reset instance) and initialize."""
        self.enter_initialization(t0, stop, parameters, tolerance)
        self.exit_initialization()

    def block(self, names: list[str]) -> ValueBlock:
        """A ValueBlock over these variables."""
        raise NotImplementedError

    def step(self, t: float, h: float) -> int:
        """One communication step from t to t + h; its status. An instance may bind this per
        instance (an FMU binds its handle in a closure), so the loop calls it as it is."""
        raise RuntimeError(f"{self.name} is not instantiated")

    def step_error(self, status: int) -> Exception:
        """What a step that returned ``status`` (a discard not asked for, an error, a fatal)
        raises, in the words of the component's kind."""
        raise NotImplementedError

    def asked_to_stop(self) -> bool:
        """After a discard: whether the component asked to end the simulation."""
        return False

    def set(self, values: dict[str, object]) -> None:
        """Set variables by name (start values, events)."""
        raise NotImplementedError

    def by_type(self, values: dict[str, object]) -> dict[str, tuple[list, list]]:
        """{type: (value references, values)} of named values, for one call per type."""
        groups: dict[str, tuple[list, list]] = {}
        for var, value in values.items():
            v = self.vars[var]
            vrs, vals = groups.setdefault(v.type, ([], []))
            vrs.append(v.valueReference)
            vals.append(value)
        return groups

    def save_state(self) -> bytes:
        raise NotImplementedError

    def load_state(self, blob: bytes) -> None:
        raise NotImplementedError

    def reset(self) -> bool:
        """Back to its state after instantiation, for the next run; False if unfit for reuse."""
        return False

    def free(self) -> None:
        raise NotImplementedError

    def _reset_record(self) -> None:
        self.messages.clear()
        self.worst_status = 0


class Kind:
    """What one kind of box is, apart from its instances; every ``ComponentSpec`` carries
    one (``spec.kind``). Subclasses: ``cosim.component.FMUKind``,
    ``cosim.python_component.PythonKind``."""

    name = ""  # the system file's key for it: fmu, python
    exportable = False  # an export or an SSP can hold it (an FMU file)

    def reference(self, spec) -> str:
        """What the system file names: the FMU's path, or 'module:Class'."""
        raise NotImplementedError

    def label(self, spec) -> str:
        """How messages name what runs it: the FMU's file name, or 'python:module:Class'."""
        raise NotImplementedError

    def runs_as(self, spec) -> str:
        """How it runs, for ``info`` and ``check-system``: 'FMI 2.0', 'in-process'."""
        raise NotImplementedError

    def code(self, spec) -> str:
        """The file whose code runs when it runs."""
        raise NotImplementedError

    def origin(self, spec) -> str:
        """Where its code came from, as a checkpoint records it."""
        raise NotImplementedError

    def digest(self, spec) -> str | None:
        """The SHA-256 of its code, for a checkpoint's or a session's fingerprint."""
        raise NotImplementedError

    def sources(self, spec) -> list[Path] | None:
        """The source files its digest covers, if a checkpoint lists them (None: its file
        alone, ``origin``)."""
        return None

    def pool_key(self, spec) -> tuple | None:
        """What an idle instance must match to serve ``spec`` again (None: never reused);
        its first and last items name the box and the instance."""
        raise NotImplementedError

    def instance(self, spec, folder: Path) -> Component:
        """The factory: a new instance of ``spec``. ``folder`` is its own for any files it
        needs (not created unless it does); files already there from another instance of
        the same spec are used as they are."""
        raise NotImplementedError
