"""The run's side of a live session: pacing, pause, single step, stop, and the page's changes.

A ``LiveControl`` is shared by the server's thread (which calls ``pause``, ``request`` and the
rest) and the run's thread, where two parts of the execution consult it:
- ``LiveFeed``, an observer: it hands every row to the pages and, between two steps, holds the
  run to its pace against the wall clock, waits while it is paused, and ends it (status
  ``stopped``) when asked to;
- ``PageChanges``, a manipulator: before the next step it applies the changes the page made,
  so each becomes a timed event at the time of that step (``events``).

Only the run's thread calls into the components: a change is checked there, first against the
variable's declared type and range, then on a spare instance of its component, for one step
(``Probe``).
Pacing, pauses and steps only decide *when* a step runs, never what it computes, so the rows
are those of the same events run without a page.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections import deque
from dataclasses import dataclass

from cosim.errors import ConfigError
from cosim.live.catalog import settable
from cosim.manipulators import Manipulator, due
from cosim.observers import Observer
from cosim.scenario import Scenario, assignments
from cosim.yamlfile import MAX_YAML_BYTES, MAX_YAML_NODES

PACES = {"x1": 1.0, "x10": 10.0, "max": 0.0}  # simulated seconds per wall second; 0: no limit
LAG_S = 0.25  # a run this far behind its pace (a slow machine) carries on from where it is
MAX_PENDING = 100  # changes not yet applied (queued, being tried, accepted); more is a client
# gone wrong
MAX_CHANGES = 10_000  # changes in one session (each one an event of session.yaml)
# session.yaml must stay a file the replay reads (cosim.yamlfile: 10 MB, 200,000 values): its
# events may use half of each, beside the scenario's own keys.
MAX_SESSION_BYTES = MAX_YAML_BYTES // 2
MAX_SESSION_VALUES = MAX_YAML_NODES // 2
KEEP_ROWS = 20_000  # rows kept for the pages (the plots' window); results.csv has them all
KEEP_NOTES = 2_000  # messages kept for the pages


class Recent:
    """The last ``keep`` items appended (by one thread), readable from another by absolute
    position: ``len`` counts every item ever appended, so a reader's cursor stays valid."""

    def __init__(self, keep: int) -> None:
        self._items: deque = deque(maxlen=keep)
        self._total = 0
        self._lock = threading.Lock()

    def append(self, item) -> None:
        with self._lock:
            self._items.append(item)
            self._total += 1

    def __len__(self) -> int:
        return self._total

    def __bool__(self) -> bool:
        return self._total > 0

    def since(self, start: int, end: int | None = None) -> list:
        """The kept items at positions start to end (default: all); older ones are gone."""
        with self._lock:
            total, items = self._total, list(self._items)
        end = total if end is None else min(end, total)
        first = total - len(items)
        return items[max(start, first) - first:max(end, first) - first]

    def last(self):
        with self._lock:
            return self._items[-1]


@dataclass(frozen=True)
class Change:
    id: int
    values: dict  # {(component, variable): value}, converted to the variables' types
    text: dict  # {'component.variable': value}, as shown and recorded


class Probe:
    """Tries a change on a spare instance of each component it sets, for one step: the spare
    is initialized with every value that component would then have (a value it refuses at
    initialization, an unknown method say, is refused there), takes the running instance's
    state if the component can save one (read with fmi2GetFMUstate, which leaves the running
    instance as it was) or else starts from the start time, gets the change and makes the
    step the change would apply before; a step that fails, or an output that is not finite,
    refuses the change. The running instances never see a refused value. Called in the run's
    thread between two steps; ``instances`` is the run's own pool (one extraction) and
    ``running`` the run's instances (``PageChanges.attach``)."""

    def __init__(self, scenario: Scenario, instances) -> None:
        self.scenario, self.instances = scenario, instances
        self.running: dict = {}

    def __call__(self, values: dict, current: dict, t: float | None = None) -> str | None:
        s = self.scenario
        start = {**s.initial_values(), **current, **values}
        for comp in dict.fromkeys(c for c, _ in values):
            params = {var: v for (c, var), v in start.items() if c == comp}
            own = {var: v for (c, var), v in values.items() if c == comp}
            inst = self.instances.acquire(s.system.components[comp])
            try:
                why = self._try(comp, inst, params, own, s.start_time if t is None else t)
            except Exception as exc:  # noqa: BLE001 - whatever it says is the reason
                said = inst.last_message() or (str(exc).strip().splitlines() or [""])[0]
                why = said or type(exc).__name__
            finally:
                self.instances.release(inst)
            if why:
                return f"component {comp} refuses it: {why}"
        return None

    def _try(self, comp: str, inst, params: dict, own: dict, t: float) -> str | None:
        """One step of the spare ``inst`` with the change ``own``; why not, or None."""
        s = self.scenario
        inst.call(lambda: inst.initialize(s.start_time, s.stop_time, params))
        running = self.running.get(comp)
        cs = inst.spec.model.coSimulation
        if running is not None and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate:
            blob = running.call(running.save_state)
            inst.call(lambda: inst.load_state(blob))
        else:
            t = s.start_time  # a fresh instance, from the start
        inst.call(lambda: inst.set(own))
        status = inst.call(lambda: inst.step(t, s.step * s.steps.get(comp, 1)))
        if status > 1:
            return inst.last_message() or f"its step at t={t:g} s returned status {status}"
        return _not_finite(inst)


def _not_finite(inst) -> str | None:
    """Why the spare's outputs cannot be the run's (a NaN or an infinity), or None."""
    import math

    from cosim.fmitypes import kind, unsupported

    names = [v.name for v in inst.spec.model.modelVariables
             if v.causality == "output" and not unsupported(v) and kind(v.type) == "Real"]
    if not names:
        return None
    block = inst.block(names)
    block.bind()
    store = [None] * block.size
    inst.call(lambda: block.get_into(store, 0))
    bad = [n for n, x in zip(block.names, store, strict=True) if not math.isfinite(x)]
    return f"its output {bad[0]} is {store[block.names.index(bad[0])]} after one step" \
        if bad else None


class LiveControl:
    """What the page asks of the run, and what the run tells the page. Thread-safe."""

    def __init__(self, scenario: Scenario, pace: str = "x1", paused: bool = False,
                 probe: Probe | None = None) -> None:
        if pace not in PACES:
            raise ConfigError(f"pace {pace!r}: choose one of {', '.join(PACES)}")
        self.scenario, self.probe = scenario, probe
        self._cond = threading.Condition()
        self.pace, self.paused = pace, paused
        self._credit = 0  # single steps granted while paused
        self.stop_reason: str | None = None
        self.rows = Recent(KEEP_ROWS)  # the recorded rows (appended by the run's thread)
        self.notes = Recent(KEEP_NOTES)  # messages for the pages, in order
        self.events: list[tuple[float, dict]] = []  # applied changes: (step time, text)
        self.current = settable(scenario)  # every settable variable's value now
        self.connected = threading.Event()  # a page has connected: the run may start
        self.ready = threading.Event()  # the run initialized: the page can be offered
        self.ended = threading.Event()
        self.status: str | None = None  # how the run ended
        self._requests: list[Change] = []
        self.accepted: list[Change] = []  # the run's thread only
        self._unapplied = 0  # changes queued, being tried or accepted, not yet applied
        self._session_bytes, self._session_values = _base_size(scenario)
        self._ids = itertools.count(1)
        self._attention = True  # the run must consult the control before its next step
        self._rebase = True
        self._wall0 = self._sim0 = 0.0
        self.held_at: float | None = None  # the row time where a paused run waits
        self.listeners: list = []  # called (from the run's thread) when it is ready or ended

    # --- the page's side -----------------------------------------------------------------------
    def state(self) -> dict:
        with self._cond:
            if self.ended.is_set():
                run = self.status
            elif not self.connected.is_set():
                run = "waiting"
            else:
                run = "paused" if self.paused else "running"
            return {"run": run, "pace": self.pace, "paused": self.paused,
                    "held_at": self.held_at, "stopping": self.stop_reason is not None}

    def set_pace(self, pace: str) -> None:
        if pace not in PACES:
            raise ConfigError(f"pace {str(pace)[:20]!r}: choose one of {', '.join(PACES)}")
        with self._cond:
            self.pace, self._rebase = pace, True
            self._poke()

    def pause(self) -> None:
        with self._cond:
            self.paused = True
            self._poke()

    def resume(self) -> None:
        with self._cond:
            self.paused, self._credit, self._rebase = False, 0, True
            self._poke()

    def step(self) -> None:
        """One macro step, then paused (a running run pauses after its current step)."""
        with self._cond:
            if self.paused:
                self._credit += 1
            self.paused = True
            self._poke()

    def stop(self, reason: str) -> None:
        """End the run after its current step (status ``stopped``, with this reason)."""
        with self._cond:
            if self.stop_reason is None:
                self.stop_reason = reason
            self.connected.set()  # a run still waiting for its first page stops too
            self._poke()

    def page_connected(self) -> None:
        with self._cond:
            self.connected.set()
            self._poke()

    def request(self, mapping) -> tuple[int, str | None]:
        """Queue a change ({'component.variable': value}) for the next step, after the checks
        that need no component (settable, type, declared range); (id, why not) if refused."""
        cid = next(self._ids)
        if not isinstance(mapping, dict) or not mapping:
            return cid, "a change must map 'component.variable' to a value"
        try:
            values = assignments(mapping, "control", self.scenario.system, initial=False)
        except ConfigError as exc:
            return cid, str(exc).removeprefix("control: ")
        unknown = [f"{c}.{v}" for c, v in values if (c, v) not in self.current]
        if unknown:
            return cid, (f"{unknown[0]} is an input that a connection or the input file sets "
                         "before every step; change its source instead")
        text = {f"{c}.{v}": value for (c, v), value in values.items()}
        size, count = _event_size(text)
        with self._cond:
            if self.ended.is_set():
                return cid, "the run has ended"
            if self._unapplied >= MAX_PENDING:
                return cid, f"{MAX_PENDING} changes are already waiting for the next step"
            if len(self.events) + self._unapplied >= MAX_CHANGES:
                return cid, f"a session holds at most {MAX_CHANGES} changes; start another"
            if self._session_bytes + size > MAX_SESSION_BYTES or \
                    self._session_values + count > MAX_SESSION_VALUES:
                return cid, ("session.yaml would outgrow what a replay reads (10 MB, 200,000 "
                             "values); start another session")
            self._session_bytes += size
            self._session_values += count
            self._unapplied += 1
            self._requests.append(Change(cid, values, text))
            self._poke()
        return cid, None

    def note(self, kind: str, **fields) -> None:
        self.notes.append({"kind": kind, **fields})

    def _poke(self) -> None:
        """Under the lock: whether the run must look here, and wake it if it waits."""
        self._attention = bool(self.paused or self.stop_reason is not None or self._requests
                               or PACES[self.pace] > 0 or self._rebase)
        self._cond.notify_all()

    # --- the run's side ------------------------------------------------------------------------
    def wait_for_page(self) -> None:
        self.ready.set()
        self._tell()
        self.connected.wait()

    def _tell(self) -> None:
        for listener in self.listeners:
            listener()

    def between_steps(self, t: float) -> bool:
        """After the row at ``t``: check the page's changes, keep the pace, wait while paused.
        False ends the run."""
        while True:
            with self._cond:
                batch, self._requests = self._requests, []
                if not batch:
                    go = self._go(t)
                    if go is not None:
                        self._poke()
                        return go
                    continue
            for change in batch:  # outside the lock: a probe instantiates a component
                self._check(change, t)

    def _go(self, t: float) -> bool | None:
        """Under the lock: False to stop, True to step now, None after a wait."""
        if self.stop_reason is not None:
            self.held_at = None
            return False
        now = time.perf_counter()
        if self.paused:
            if self._credit:
                self._credit -= 1
                self._rebase, self.held_at = True, None
                return True
            self.held_at = t
            self._cond.wait()
            return None
        self.held_at = None
        speed = PACES[self.pace]
        if self._rebase or speed == 0:
            self._wall0, self._sim0, self._rebase = now, t, False
            return True
        target = self._wall0 + (t - self._sim0) / speed
        if now >= target:
            if now - target > LAG_S:
                self._wall0, self._sim0 = now, t
            return True
        self._cond.wait(target - now)
        return None

    def _check(self, change: Change, t: float) -> None:
        reason = self.probe(change.values, self.current, t) if self.probe else None
        if reason:
            self.gone(change)
            self.note("rejected", id=change.id, set=change.text, reason=reason)
        else:
            self.accepted.append(change)
            self.note("accepted", id=change.id, set=change.text, t=t)

    def gone(self, change: Change, applied: bool = False) -> None:
        """A change left the queue (applied, or refused: its session budget comes back)."""
        with self._cond:
            self._unapplied -= 1
            if not applied:
                size, count = _event_size(change.text)
                self._session_bytes -= size
                self._session_values -= count

    def finish(self, status: str) -> None:
        with self._cond:
            self.status = status
            self.ended.set()
            self._poke()
        self._tell()


class LiveFeed(Observer):
    """The rows to the pages; between steps, the page's pace, pauses and stop."""

    def __init__(self, control: LiveControl, on_start=None) -> None:
        self.control, self.on_start = control, on_start

    @property
    def stop_reason(self) -> str | None:
        return self.control.stop_reason

    def start(self, columns: list[str], n_steps: int) -> None:
        if self.on_start:
            self.on_start()
        self.control.wait_for_page()

    def row(self, row: list) -> bool | None:
        c = self.control
        c.rows.append(row)
        if c._attention:
            return c.between_steps(row[0])
        return None

    def finish(self) -> None:
        if self.on_start and self.control.stop_reason is not None and self.control.rows:
            self.on_start()  # the session ends where the run was stopped


class PageChanges(Manipulator):
    """Before each step, the page's accepted changes: each one an event at that step's time.
    It follows the scenario's own events too, to know every variable's current value."""

    def __init__(self, control: LiveControl, on_applied=None) -> None:
        self.control, self.on_applied = control, on_applied
        self._events, self._done = control.scenario.events, 0

    def attach(self, components: dict) -> None:
        if self.control.probe is not None:  # the probe reads their state
            self.control.probe.running = components

    def before_step(self, t: float, set_values) -> None:
        c, events = self.control, self._events
        while self._done < len(events) and due(events[self._done].t, t):
            c.current.update(events[self._done].values)
            self._done += 1
        if not c.accepted:
            return
        changes, c.accepted = c.accepted, []
        for change in changes:
            set_values(change.values)
            c.gone(change, applied=True)
            c.current.update(change.values)
            c.events.append((t, change.text))
            c.note("applied", id=change.id, set=change.text, t=t)
        if self.on_applied:
            self.on_applied()


def _event_size(text: dict) -> tuple[int, int]:
    """(bytes, values) an applied change adds to session.yaml: one event."""
    import yaml

    return (len(yaml.safe_dump([{"t": 1e9, "set": text}], allow_unicode=True)) + 8,
            5 + 2 * len(text))


def _base_size(scenario: Scenario) -> tuple[int, int]:
    """(bytes, values) of session.yaml before the page's changes (digests aside, a few kB)."""
    from cosim.live.session import text

    body = text(scenario, [])
    return len(body.encode()) + 4096, body.count(":") + body.count("- ") + 64
