"""The execution: owns the time loop, the component instances and the run's life cycle.

The parts are libcosim's: an ``Algorithm`` (``cosim.algorithms``) decides the step order and
what inputs read, ``Manipulator``s (``cosim.manipulators``, the scenario's events among them)
change values before a step, and ``Observer``s (``cosim.observers``) see every row; an
observer whose ``row`` returns False stops the run (status ``stopped``).

Fixed step h, communication points t_k from the integer step index (``cosim.clock``). A
component with its own step m h (m macro steps) steps at t_k with k divisible by m and
publishes its outputs at t_k + m h; in between, others read its previous outputs. A row is
recorded at t0 after initialization and at every t_k + h after the step.

An execution gets everything at construction and runs once: ``initialize()`` instantiates and
initializes every component with the run's values, so that a component that rejects them is a
``ConfigError`` before anything is written; ``run()`` (which initializes first if that has not
happened) then steps to the end and gives every instance back, however it ends.
"""

from __future__ import annotations

import base64
import functools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cosim import algorithms, checkpoint
from cosim.algorithms import Algorithm
from cosim.clock import Clock
from cosim.cycles import step_order
from cosim.errors import ConfigError, reason
from cosim.instances import FreshInstances
from cosim.interface import Component
from cosim.manipulators import Manipulator, TimedEvents
from cosim.observers import Observer
from cosim.scenario import Scenario
from cosim.wiring import Wiring


class ComponentError(RuntimeError):
    def __init__(self, component: str, t: float, reason: str) -> None:
        super().__init__(f"{component} failed at t={t:g} s: {reason}")
        self.component, self.t, self.reason = component, t, reason


MAX_INIT_PASSES = 100  # fixed-point passes over the connections in Initialization Mode
# The passes repeat until no value changes at all (a contracting loop gets there, to the last
# bit, long before the limit); if the last pass still moved, it is accepted when every Real
# moved by at most this much relative to its size (absolutely, below 1) and nothing else did.
INIT_TOLERANCE = 1e-12
# completed, terminated (a component asked to stop), stopped (an observer did): normal ends
ENDED = frozenset({"completed", "terminated", "stopped"})


class StopRequested(Exception):  # noqa: N818 - not an error: a normal end
    """A component asked to end the simulation (fmi2Discard with fmi2Terminated set, say):
    the run ends normally. ``wording``: how the summary says it."""

    def __init__(self, component: str, t: float, wording: str = "asked to stop") -> None:
        super().__init__(f"{component} asked to stop at t={t:g} s")
        self.component, self.t, self.wording = component, t, wording


class _ObserverStop(Exception):  # noqa: N818 - not an error: a normal end
    def __init__(self, observer: str, t: float, reason: str | None = None) -> None:
        super().__init__(f"{observer} stopped the run at t={t:g} s")
        self.observer, self.t = observer, t
        self.reason = reason or "an observer stopped the run"


class FMITimer:
    """Accumulates the wall time spent inside the components' calls (for benchmarks)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.calls = 0

    def wrap(self, fn):
        clock = time.perf_counter

        def timed(*args):
            start = clock()
            try:
                return fn(*args)
            finally:
                self.seconds += clock() - start
                self.calls += 1

        return timed

    def install(self, wiring: Wiring) -> None:
        for block in list(wiring.readers.values()) + [b for b, _ in wiring.writers.values()]:
            block.wrap_calls(self.wrap)


@dataclass(frozen=True)
class Checkpoints:
    """Save a checkpoint every ``every_s`` simulated seconds, stamped with ``fingerprint``
    (``cosim.checkpoint.fingerprint``): ``write`` is called with its JSON text and writes it
    atomically (in the run's locked folder); ``path`` names it in messages."""

    every_s: float
    path: Path
    fingerprint: dict
    write: Callable[[str], None]


@dataclass(frozen=True)
class Restore:
    """Continue from checkpoint document ``doc`` (its schema checked by
    ``cosim.checkpoint.check``), read from ``path`` (named in errors)."""

    doc: dict
    path: Path


@dataclass
class RunResult:
    status: str  # completed | terminated | stopped | failed | interrupted
    wall_time_s: float
    steps_done: int
    failure: dict | None = None
    applied: list | None = None  # [{"t": time, "set": {"instance.variable": value}}]


class Execution:
    """Runs a scenario once with an algorithm, manipulators and observers."""

    def __init__(self, scenario: Scenario, algorithm: str | Algorithm = "gauss-seidel", *,
                 observers=(), instances=None, manipulators: list[Manipulator] = (),
                 log_sink=None, checkpoints: Checkpoints | None = None,
                 restore: Restore | None = None, timer: FMITimer | None = None) -> None:
        """``instances``: an InstancePool lends instances that outlive the run (default: the
        run's own); ``log_sink(t, instance, status, category, message)`` sees every message a
        component logs; ``timer`` measures the time spent inside the components."""
        self.scenario = scenario
        self.algorithm = algorithms.algorithm(algorithm)
        self.observers = list(observers)
        self.instances = instances
        # The scenario's events and input signals always apply; a caller may add its own.
        self.manipulators = [TimedEvents(scenario.events),
                             *([scenario.inputs] if scenario.inputs else []), *manipulators]
        self.log_sink = log_sink
        self.checkpoints = checkpoints
        self.restore = restore
        self.timer = timer
        system = scenario.system
        default = step_order(list(system.components), system.connections, system.order)
        self.order = self.algorithm.order(default)
        if sorted(self.order) != sorted(default):
            raise ValueError(f"algorithm {self.algorithm.name!r} must order every component "
                             f"once: {default}, got {self.order}")
        self.clock = Clock(scenario.start_time, scenario.step)
        self.columns = [f"{c}.{v}" for c, v in scenario.record]
        self.stop_requested = False  # set from a signal handler: end cleanly after this step
        self.loop_seconds = 0.0  # wall time of the macro steps alone
        self.applied: list[dict] = []  # what the manipulators set, when
        self._comps: dict[str, Component] = {}
        self._pool = None
        self._state = "new"  # new -> initialized -> done
        self._k = 0
        self._now = scenario.start_time  # the time of the step being taken

    def _initial_values(self) -> dict[str, dict[str, object]]:
        s = self.scenario
        values: dict[str, dict[str, object]] = {n: {} for n in s.system.components}
        initial = s.initial_values()
        if s.inputs is not None:  # set in Initialization Mode, as FMPy sets them
            initial.update(s.inputs.initial_values(s.start_time))
        for (comp, var), value in initial.items():
            values[comp][var] = value
        return values

    def _tolerance(self, name: str) -> float | None:
        """The scenario's relative tolerance, else the component's own DefaultExperiment
        tolerance, else none (FMPy's rule)."""
        if self.scenario.relative_tolerance is not None:
            return self.scenario.relative_tolerance
        experiment = getattr(self.scenario.system.components[name].model, "defaultExperiment",
                             None)
        tolerance = getattr(experiment, "tolerance", None)
        return None if tolerance is None else float(tolerance)

    # --- initialization ------------------------------------------------------------------------
    def initialize(self) -> None:
        """Instantiate and initialize every component with the run's values and the initial
        values propagated over the connections. A component that rejects them (an
        out-of-range OD, R_min >= R_max, ...) is a ConfigError naming it and its reason; its
        instances are then given back, and nothing exists to clean up."""
        if self._state != "new":
            raise RuntimeError("an Execution initializes once")
        s = self.scenario
        self._pool = self.instances or FreshInstances()
        comps = self._comps
        initial = self._initial_values()
        try:
            for name in self.order:
                comps[name] = self._pool.acquire(s.system.components[name])
                if self.log_sink is not None:
                    comps[name].log_sink = self._log
            for name in self.order:
                self._init_call(name, initial[name], lambda n=name: comps[n].enter_initialization(
                    s.start_time, s.stop_time, initial[n], self._tolerance(n)))
            w = self._wiring = Wiring(s, comps, self.order)
            w.bind()
            try:
                self._propagate_initial_values(comps)
            except ComponentError as exc:
                raise ConfigError(f"{s.path}: initialization failed: {exc.component}: "
                                  f"{self._explain(comps, exc)}") from None
            for name in self.order:
                self._init_call(name, initial[name], comps[name].exit_initialization)
            w.forget_inputs()  # the first step sets every input again
            if self.timer:
                self.timer.install(w)
        except BaseException:
            self.close()
            raise
        self._state = "initialized"

    def _init_call(self, name: str, values: dict, fn) -> None:
        comp = self._comps[name]
        try:
            comp.call(fn)
        except Exception as exc:  # noqa: BLE001 - report what the component said
            said = comp.last_message() or reason(exc)
            shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
            raise ConfigError(f"{self.scenario.path}: component {name} rejected its parameters "
                              f"({shown}): {said}") from None

    def close(self) -> None:
        """Give every instance back (freed, or reset into the pool); the run cannot go on."""
        pool, self._pool = self._pool, None
        comps, self._comps = self._comps, {}
        self._state = "done"
        if pool is None:
            return
        for c in comps.values():
            c.log_sink = None
            pool.release(c)
        if pool is not self.instances:
            pool.close()

    def __enter__(self) -> Execution:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the run -------------------------------------------------------------------------------
    def run(self) -> RunResult:
        if self._state == "new":
            self.initialize()
        if self._state != "initialized":
            raise RuntimeError("an Execution runs once")
        s, comps, w = self.scenario, self._comps, self._wiring
        start = time.perf_counter()
        status, failure = "completed", None
        try:
            # A checkpoint is loaded before any observer starts: one it refuses touches no file.
            first = 0 if self.restore is None else self._restore(comps, self.restore)
            if first:  # what applied before the checkpoint, as it applied
                self.applied = [_applied(t, v) for t, v in
                                self.manipulators[0].applied_before(self.clock.time, first)]
            for m in self.manipulators:
                m.attach(comps)
            for o in self.observers:
                o.start(self.columns, s.n_steps)
            if self.restore is None:
                for name in self.order:
                    self._check(name, s.start_time, self._guard(
                        name, s.start_time,
                        lambda n=name: comps[n].call(lambda: w.read(n, publish_now=True))))
                self._record(s.start_time)
            else:
                for o in self.observers:
                    o.state_restored(first, self.restore.doc["rows"])
            self._k = first
            self._loop(comps, first)
            self._k = s.n_steps
        except ComponentError as exc:
            status = "failed"
            failure = {"component": exc.component, "time_s": exc.t,
                       "reason": self._explain(comps, exc)}
        except StopRequested as exc:
            status = "terminated"
            failure = {"component": exc.component, "time_s": exc.t, "reason": exc.wording}
        except _ObserverStop as exc:
            status = "stopped"
            failure = {"observer": exc.observer, "time_s": exc.t, "reason": exc.reason}
        except KeyboardInterrupt:
            status = "interrupted"
        except OSError as exc:  # the master's own files: a full disk, a removed folder
            status = "failed"
            failure = {"component": "master", "time_s": self.clock.time(self._k),
                       "reason": _os_reason(exc)}
        except MemoryError:
            status = "failed"
            failure = {"component": "master", "time_s": self.clock.time(self._k),
                       "reason": "out of memory (the recorded rows and the FMUs need more "
                                 "than this process may have)"}
        finally:
            self.close()
            for o in self.observers:
                try:
                    o.finish()
                except OSError as exc:
                    if failure is None:
                        status, failure = "failed", {
                            "component": "master", "time_s": self.clock.time(self._k),
                            "reason": _os_reason(exc)}
        return RunResult(status, time.perf_counter() - start, self._k, failure, self.applied)

    def _loop(self, comps: dict[str, Component], first: int) -> None:
        """The macro steps. An exception inside is the current component's failure."""
        s, w, alg, clock = self.scenario, self._wiring, self.algorithm, self.clock
        n = s.n_steps
        every = clock.whole_steps(self.checkpoints.every_s, "checkpoint_every") \
            if self.checkpoints else 0
        every_row = s.output_every
        plan = self._plan(comps)
        late = [(p[0], p[1]) for p in plan if p[-1]]
        # What each manipulator sets applies at the step's time, self._now.
        asks = [(m.before_step, functools.partial(self._apply_now, comps, m.records))
                for m in self.manipulators]
        pending, isfinite = w.pending, math.isfinite
        rows = self._row_writers()
        record, store = w.record, w.store
        latch = w.latch if w.latched else None  # delayed connections whose writer steps first
        # `name` and `at` say which component an exception belongs to and after how many macro
        # steps; None outside the component calls, so a master error (a full disk, say) is not
        # blamed on a component. The time is computed only for a failure.
        name, at = None, 0
        stopping: StopRequested | None = None  # who asked to stop, in this macro step
        started = time.perf_counter()
        time_of = clock.time
        t_next = time_of(first)
        try:
            for k in range(first, n):
                self._k = k
                if self.stop_requested:
                    raise KeyboardInterrupt
                t, t_next = t_next, time_of(k + 1)
                self._now = t
                for before_step, set_values in asks:
                    before_step(t, set_values)
                if latch:
                    latch()
                source = alg.inputs(store)
                for name, m, step, h, put, pick, get_into, target, base, reals, wait in plan:
                    if k % m:
                        continue
                    at = k
                    if put is not None:
                        put(pick(source))
                    status = step(t, h)
                    if status:
                        if status == 2 and comps[name].asked_to_stop():
                            # FMI 2.0, 4.2.3: the slave ends the simulation; its outputs and
                            # the others' steps still complete this communication point.
                            stopping = stopping or StopRequested(name, time_of(k + m),
                                                                 comps[name].stop_wording)
                        elif status > 1:
                            raise comps[name].step_error(status)
                    at = k + m
                    get_into(target, base)
                    if wait:
                        pending.add(name)
                    for a, b in reals:
                        if not isfinite(sum(target[a:b])):
                            problem = w.non_finite(name, target, base)
                            if problem:
                                raise ComponentError(name, time_of(at), problem)
                name = None
                for late_name, m in late:  # published at the end of its own step
                    if (k + 1) % m == 0 and late_name in pending:
                        w.publish(late_name)
                if (k + 1) % every_row == 0 or k + 1 == n:
                    self._k = k + 1  # an observer that stops the run here saw this step done
                    row = [t_next, *record(store)]
                    for observer, row_of in rows:
                        if row_of(row) is False:
                            self._stopped_by(observer, t_next)
                if stopping:
                    self._k = k + 1
                    raise stopping
                if every and (k + 1) % every == 0 and k + 1 < n:
                    self._checkpoint(comps, k + 1)
        except (ComponentError, KeyboardInterrupt, StopRequested, _ObserverStop):
            raise
        except Exception as exc:
            if name is None:
                raise
            comps[name].worst_status = max(comps[name].worst_status,
                                           int(getattr(exc, "status", 3) or 3))
            raise ComponentError(name, time_of(at), reason(exc)) from exc
        finally:
            self.loop_seconds = time.perf_counter() - started

    def _plan(self, comps: dict[str, Component]) -> list[tuple]:
        """Per component in step order, everything its part of a macro step calls, bound
        once: (name, its step in macro steps, step, its length, and ``Wiring.stepper``'s)."""
        s, w, alg = self.scenario, self._wiring, self.algorithm
        plan = []
        for name in self.order:
            m = s.steps.get(name, 1)
            step = comps[name].step
            if self.timer:
                step = self.timer.wrap(step)
            plan.append((name, m, step, self.clock.span(m),
                         *w.stepper(name, alg.publishes_at_once(m))))
        return plan

    def _row_writers(self) -> list[tuple]:
        """(observer, its row method) for each observer that looks at rows."""
        return [(o, o.row) for o in self.observers
                if getattr(o.row, "__func__", None) is not Observer.row]

    def _stopped_by(self, observer, t: float) -> None:
        raise _ObserverStop(type(observer).__name__, t, getattr(observer, "stop_reason", None))

    def _propagate_initial_values(self, comps: dict[str, Component]) -> None:
        """In Initialization Mode, set every connected input from its source's initial output,
        in step order, and repeat until no value changes (or, after ``MAX_INIT_PASSES``, the
        last two passes agree within ``INIT_TOLERANCE``) over an algebraic loop of initial
        values, as FMPy and libcosim do: the t0 row shows the propagated values. Only the
        outputs a connection carries are read; a component with none is not read at all. A
        NaN or infinite output stops the run, naming its component."""
        s, w = self.scenario, self._wiring
        t0 = s.start_time
        for name in self.order:  # the start values' outputs, before any input is set
            self._check(name, t0, self._guard(name, t0, lambda n=name: comps[n].call(
                lambda: w.read_sources(n))))
        fed = [n for n in self.order if w.writers[n][0].size]
        for _ in range(MAX_INIT_PASSES):
            before = list(w.store)
            for name in fed:
                changed = self._guard(name, t0, lambda n=name: comps[n].call(
                    lambda: w.set_inputs(n, w.store)))
                if changed:  # an FMU whose inputs are as they were has nothing new to say
                    self._check(name, t0, self._guard(name, t0, lambda n=name: comps[n].call(
                        lambda: w.read_sources(n))))
            if w.store == before:
                return
        if _settled(before, w.store):
            return
        raise ComponentError("master", t0, f"the initial values did not settle in "
                             f"{MAX_INIT_PASSES} passes over the connections (an algebraic "
                             f"loop whose values still change by more than {INIT_TOLERANCE:g} "
                             "relative); break the loop or give the inputs start values that "
                             "satisfy it")

    @staticmethod
    def _check(name: str, t: float, problem: str | None) -> None:
        if problem:
            raise ComponentError(name, t, problem)

    def _log(self, name: str, status: int, category: str, text: str) -> None:
        self.log_sink(self.clock.time(self._k), name, status, category, text)

    # --- checkpoints ---------------------------------------------------------------------------
    def _checkpoint(self, comps, k_next: int) -> None:
        """Every FMU's serialized state plus the master's own (cosim.checkpoint's format),
        written atomically."""
        states = {name: base64.b64encode(c.save_state()).decode("ascii")
                  for name, c in comps.items()}
        files: dict = {}
        for o in self.observers:
            o.flush()
            files.update(o.checkpoint_data())
        s, w = self.scenario, self._wiring
        doc = {"format": checkpoint.FORMAT, "k_next": k_next,
               "rows": k_next // s.output_every + 1,
               "n_steps": s.n_steps, "t_next": self.clock.time(k_next),
               "columns": self.columns, "fingerprint": self.checkpoints.fingerprint,
               "files": files,
               "outputs": w.outputs(), "pending": w.pending_named(),
               "manipulators": [m.progress() for m in self.manipulators], "fmu_states": states}
        doc["sha256"] = checkpoint.body_digest(doc)
        self.checkpoints.write(json.dumps(doc))  # atomically, in the run's own locked folder

    def _restore(self, comps, restore: Restore) -> int:
        """Load a checkpoint whose schema the caller has checked (``checkpoint.check``, as
        ``resume_run`` does before reading any file), after the checks that need this run's
        wiring; a misfit is a ConfigError."""
        doc, path = restore.doc, restore.path
        kinds = self._wiring.kinds()
        checkpoint.check_values(doc["outputs"], kinds, "outputs", path)
        checkpoint.check_values(doc["pending"], kinds, "pending", path, subset=True)
        if len(doc["manipulators"]) != len(self.manipulators):
            raise checkpoint.misfit(path, f"it holds {len(doc['manipulators'])} manipulators' "
                                    f"progress, this run has {len(self.manipulators)}")
        k_next = doc["k_next"]
        for m, p in zip(self.manipulators, doc["manipulators"], strict=True):
            problem = m.check_progress(p, self.clock.time(k_next - 1))
            if problem:
                raise checkpoint.misfit(path, problem)
        for name, c in comps.items():
            blob = checkpoint.fmu_state(doc, name, path)
            sink, c.log_sink = c.log_sink, None  # a refused state must not touch fmu.log
            try:
                c.call(lambda c=c, blob=blob: c.load_state(blob))  # remembers a fatal status
            except Exception as exc:  # noqa: BLE001 - a damaged state is bad input, not a crash
                said = c.last_message() or reason(exc)
                raise ConfigError(f"{path}: component {name} refused its saved state ({said}); "
                                  "the checkpoint is damaged or from another version") from None
            finally:
                c.log_sink = sink
        self._wiring.load(doc["outputs"], doc["pending"])
        for m, p in zip(self.manipulators, doc["manipulators"], strict=True):
            m.restore(p)
        return k_next

    # --- events, rows, failures ----------------------------------------------------------------
    def _apply_now(self, comps: dict[str, Component], record: bool, values: dict) -> None:
        self._apply(comps, values, self._now, record)

    def _apply(self, comps: dict[str, Component], values: dict, t: float,
               record: bool = True) -> None:
        """Set ``{(component, variable): value}`` (a manipulator's change) before the step."""
        if record:
            self.applied.append(_applied(t, values))
        by_comp: dict[str, dict[str, object]] = {}
        for (comp, var), value in values.items():
            by_comp.setdefault(comp, {})[var] = value
        for comp, values in by_comp.items():
            self._guard(comp, t, lambda c=comp, v=values: comps[c].call(lambda: comps[c].set(v)))
        if record:  # an event may set a connected input; input signals never do
            self._wiring.forget_inputs()

    def _record(self, t: float) -> None:
        row = [t, *self._wiring.record(self._wiring.store)]
        for o in self.observers:
            if o.row(row) is False:  # its ``stop_reason``, if it gives one, says why
                self._stopped_by(o, t)

    @staticmethod
    def _guard(name: str, t: float, fn):
        try:
            return fn()
        except ComponentError:
            raise
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - any FMU failure stops the run with its reason
            raise ComponentError(name, t, reason(exc)) from exc

    def _explain(self, comps: dict[str, Component], failure: ComponentError) -> str:
        """The FMU's own logged message, if it left one, after fmpy's status text."""
        reason = failure.reason.rstrip(".")
        said = comps[failure.component].last_messages(besides=reason) \
            if failure.component in comps else None
        return f"{reason}: {said}" if said and said not in reason else reason


def _settled(before: list, after: list) -> bool:
    """Two passes agree: every float within ``INIT_TOLERANCE`` (relative, or absolute below
    1), every other value equal."""
    for a, b in zip(before, after, strict=True):
        if a == b:
            continue
        if not (isinstance(a, float) and isinstance(b, float)) or \
                abs(a - b) > INIT_TOLERANCE * max(1.0, abs(a), abs(b)):
            return False
    return True


def _applied(t: float, values: dict) -> dict:
    return {"t": t, "set": {f"{c}.{v}": x for (c, v), x in values.items()}}


def _os_reason(exc: OSError) -> str:
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"
