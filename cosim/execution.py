"""The execution: owns the time loop, the FMU instances and the run's life cycle.

The parts are libcosim's: an ``Algorithm`` (``cosim.algorithms``) decides the step order and
what inputs read, ``Manipulator``s (``cosim.manipulators``, the scenario's events among them)
change values before a step, and ``Observer``s (``cosim.observers``) see every row.

Fixed step h, communication points t_k = t0 + k h. A component with its own step m h (m macro
steps) steps at t_k with k divisible by m and publishes its outputs at t_k + m h; in between,
others read its previous outputs. A row is recorded at t0 after initialization and at every
t_k + h after the step.
"""

from __future__ import annotations

import base64
import json
import time
from dataclasses import dataclass
from pathlib import Path

from cosim import algorithms, checkpoint
from cosim.algorithms import Algorithm
from cosim.component import Component
from cosim.errors import FMIStatusError
from cosim.instances import FreshInstances
from cosim.manipulators import Manipulator, TimedEvents
from cosim.scenario import Scenario
from cosim.system import step_order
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
ENDED = frozenset({"completed", "terminated"})  # the statuses of a run that ended normally


class StopRequested(Exception):  # noqa: N818 - not an error: a normal end
    """A component returned fmi2Discard with fmi2Terminated set: the run ends normally."""

    def __init__(self, component: str, t: float) -> None:
        super().__init__(f"{component} asked to stop at t={t:g} s")
        self.component, self.t = component, t


class FMITimer:
    """Accumulates the wall time spent inside the FMUs' C functions (for benchmarks)."""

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


@dataclass
class RunResult:
    status: str  # completed | terminated (a component asked to stop) | failed | interrupted
    wall_time_s: float
    steps_done: int
    failure: dict | None = None


class Execution:
    """Runs a scenario with an algorithm, manipulators and observers."""

    def __init__(self, scenario: Scenario, algorithm: str | Algorithm = "gauss-seidel",
                 observers: list | None = None, instances=None,
                 manipulators: list[Manipulator] | None = None) -> None:
        self.scenario = scenario
        self.algorithm = algorithms.algorithm(algorithm)
        self.observers = observers or []
        # An InstancePool keeps the FMU instances between runs; by default each run has its own.
        self.instances = instances
        # The scenario's events always apply; a caller may add manipulators of its own.
        self.manipulators = [TimedEvents(scenario.events), *(manipulators or [])]
        default = step_order(scenario.system)
        self.order = self.algorithm.order(default)
        if sorted(self.order) != sorted(default):
            raise ValueError(f"algorithm {self.algorithm.name!r} must order every component "
                             f"once: {default}, got {self.order}")
        self.columns = [f"{c}.{v}" for c, v in scenario.record]
        self.stop_requested = False  # set from a signal handler: end cleanly after this step
        self.checkpoint_every: float | None = None  # simulated seconds between checkpoints
        self.checkpoint_path: Path | None = None  # named in messages
        self.checkpoint_sink = None  # called with each checkpoint's JSON text; writes it
        self.restore: dict | None = None  # a checkpoint to continue from
        self.fingerprint: dict | None = None  # cosim.checkpoint.fingerprint of this run
        # Called with (t, instance, status, category, message) for every FMU log message.
        self.log_sink = None
        self.fmi_timer: FMITimer | None = None  # set to measure the time spent inside FMUs
        self.loop_seconds = 0.0  # wall time of the macro steps alone

    def _initial_values(self) -> dict[str, dict[str, object]]:
        values: dict[str, dict[str, object]] = {n: {} for n in self.scenario.system.components}
        for (comp, var), value in self.scenario.initial_values().items():
            values[comp][var] = value
        return values

    def preflight(self) -> None:
        """Instantiate and initialize every component with the run's values, then free them.

        A component that rejects its parameters (an out-of-range OD, R_min >= R_max, ...)
        fails here, before any output exists, as a ConfigError naming it and its reason.
        """
        from cosim.errors import ConfigError

        s = self.scenario
        instances = self.instances or FreshInstances()
        comps: dict[str, Component] = {}
        initial = self._initial_values()
        try:
            for name in self.order:
                comps[name] = instances.acquire(s.system.components[name])
                try:
                    comps[name].call(lambda n=name: comps[n].initialize(
                        s.start_time, s.stop_time, initial[n]))
                except Exception as exc:  # noqa: BLE001 - report what the FMU said
                    reason = comps[name].last_message() or str(exc).strip().splitlines()[0]
                    values = ", ".join(f"{k}={v!r}" for k, v in initial[name].items())
                    raise ConfigError(f"{s.path}: component {name} rejected its parameters "
                                      f"({values}): {reason}") from None
        finally:
            self._give_back(instances, comps)

    def run(self) -> RunResult:
        s = self.scenario
        instances = self.instances or FreshInstances()
        comps: dict[str, Component] = {}
        start = time.perf_counter()
        self._k = 0
        status, failure = "completed", None
        for m in self.manipulators:  # a second run starts over
            m.restore(0)
        try:
            for name in self.order:
                comps[name] = instances.acquire(s.system.components[name])
                if self.log_sink is not None:
                    comps[name].log_sink = self._log
            initial = self._initial_values()
            for name in self.order:
                self._guard(name, s.start_time, lambda n=name: comps[n].call(
                    lambda: comps[n].enter_initialization(s.start_time, s.stop_time,
                                                          initial[n])))
            w = self._wiring = Wiring(s, comps, self.order)
            w.bind()
            self._propagate_initial_values(comps)
            for name in self.order:
                self._guard(name, s.start_time,
                            lambda n=name: comps[n].call(comps[n].exit_initialization))
            w.forget_inputs()  # the first step sets every input again
            if self.fmi_timer:
                self.fmi_timer.install(w)
            # A checkpoint is loaded before any observer starts: one it refuses touches no file.
            first = 0 if self.restore is None else self._restore(comps, self.restore)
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
                    o.state_restored(first, self.restore["rows"])
            self._k = first
            self._loop(comps, first)
            self._k = s.n_steps
        except ComponentError as exc:
            status = "failed"
            failure = {"component": exc.component, "time_s": exc.t,
                       "reason": self._explain(comps, exc)}
        except StopRequested as exc:
            status = "terminated"
            how = ("fmi3DoStep's terminateSimulation" if comps[exc.component].fmi == 3 else
                   "fmi2Discard with fmi2Terminated")
            failure = {"component": exc.component, "time_s": exc.t,
                       "reason": f"asked to stop ({how})"}
        except KeyboardInterrupt:
            status = "interrupted"
        except OSError as exc:  # the master's own files: a full disk, a removed folder
            status = "failed"
            failure = {"component": "master", "time_s": s.start_time + self._k * s.step,
                       "reason": _os_reason(exc)}
        except MemoryError:
            status = "failed"
            failure = {"component": "master", "time_s": s.start_time + self._k * s.step,
                       "reason": "out of memory (the recorded rows and the FMUs need more "
                                 "than this process may have)"}
        finally:
            self._give_back(instances, comps)
            for o in self.observers:
                try:
                    o.finish()
                except OSError as exc:
                    if failure is None:
                        status, failure = "failed", {
                            "component": "master", "time_s": s.start_time + self._k * s.step,
                            "reason": _os_reason(exc)}
        return RunResult(status, time.perf_counter() - start, self._k, failure)

    def _loop(self, comps: dict[str, Component], first: int) -> None:
        """The macro steps. An exception inside is the current component's failure."""
        s, w, alg = self.scenario, self._wiring, self.algorithm
        h, t0, n = s.step, s.start_time, s.n_steps
        every = round(self.checkpoint_every / h) if self.checkpoint_every else 0
        plan = [(name, m, *comps[name].step_function(), alg.publishes_at_once(m))
                for name in self.order for m in (s.steps.get(name, 1),)]
        if self.fmi_timer:
            plan = [(n, m, self.fmi_timer.wrap(f), c, now) for n, m, f, c, now in plan]
        late = [(name, m) for name, m, *_, now in plan if not now]
        # `name` and `at` say which component an exception belongs to and when; None outside the
        # FMI calls, so a master error (a full disk, say) is not blamed on a component.
        name, at = None, t0
        stopping: StopRequested | None = None  # who asked to stop, in this macro step
        started = time.perf_counter()
        try:
            for k in range(first, n):
                self._k = k
                if self.stop_requested:
                    raise KeyboardInterrupt
                t = t0 + k * h
                for m in self.manipulators:
                    m.before_step(t, lambda values, t=t: self._apply(comps, values, t))
                source = alg.inputs(w.store)
                for name, m, do_step, handle, now in plan:
                    if k % m:
                        continue
                    at = t
                    w.set_inputs(name, source)
                    status = do_step(handle, t, m * h, 1)
                    if status == 2 and comps[name].asked_to_stop():
                        # FMI 2.0, 4.2.3: the slave ends the simulation; its outputs and the
                        # others' steps still complete this communication point.
                        stopping = stopping or StopRequested(name, t + m * h)
                    elif status > 1:
                        raise FMIStatusError(f"fmi{comps[name].fmi}DoStep", status)
                    at = t + m * h
                    self._check(name, at, w.read(name, publish_now=now))
                name = None
                for late_name, m in late:  # published at the end of its own step
                    if (k + 1) % m == 0 and late_name in w.pending:
                        w.publish(late_name)
                self._record(t + h)
                if stopping:
                    self._k = k + 1
                    raise stopping
                if every and (k + 1) % every == 0 and k + 1 < n:
                    self._checkpoint(comps, k + 1)
        except (ComponentError, KeyboardInterrupt, StopRequested):
            raise
        except Exception as exc:
            if name is None:
                raise
            comps[name].worst_status = max(comps[name].worst_status,
                                           int(getattr(exc, "status", 3) or 3))
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else \
                type(exc).__name__
            raise ComponentError(name, at, reason) from exc
        finally:
            self.loop_seconds = time.perf_counter() - started

    def _propagate_initial_values(self, comps: dict[str, Component]) -> None:
        """In Initialization Mode, set every connected input from its source's initial output,
        in step order, and repeat until no value changes (or, after ``MAX_INIT_PASSES``, the
        last two passes agree within ``INIT_TOLERANCE``) over an algebraic loop of initial
        values, as FMPy and libcosim do: the t0 row shows the propagated values. A NaN or
        infinite output stops the run, naming its component."""
        s, w = self.scenario, self._wiring
        t0 = s.start_time
        for name in self.order:  # the start values' outputs, before any input is set
            self._check(name, t0, self._guard(
                name, t0, lambda n=name: comps[n].call(lambda: w.read(n, publish_now=True))))
        before = None
        for _ in range(MAX_INIT_PASSES):
            before = list(w.store)
            for name in self.order:
                self._check(name, t0, self._guard(name, t0, lambda n=name: comps[n].call(
                    lambda: (w.set_inputs(n, w.store), w.read(n, publish_now=True))[1])))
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
        s = self.scenario
        self.log_sink(s.start_time + getattr(self, "_k", 0) * s.step, name, status, category,
                      text)

    def _give_back(self, instances, comps: dict[str, Component]) -> None:
        for c in comps.values():
            c.log_sink = None
            instances.release(c)
        if instances is not self.instances:
            instances.close()

    # --- checkpoints ---------------------------------------------------------------------------
    def _checkpoint(self, comps, k_next: int) -> None:
        """Every FMU's serialized state plus the master's own (cosim.checkpoint's format 1),
        written atomically."""
        states = {name: base64.b64encode(c.save_state()).decode("ascii")
                  for name, c in comps.items()}
        files: dict = {}
        for o in self.observers:
            o.flush()
            files.update(o.checkpoint_data())
        s, w = self.scenario, self._wiring
        doc = {"format": checkpoint.FORMAT, "k_next": k_next, "rows": k_next + 1,
               "n_steps": s.n_steps, "t_next": float(s.start_time + k_next * s.step),
               "columns": self.columns, "fingerprint": self.fingerprint or {}, "files": files,
               "outputs": w.outputs(), "pending": w.pending_named(),
               "manipulators": [m.progress() for m in self.manipulators], "fmu_states": states}
        doc["sha256"] = checkpoint.body_digest(doc)
        self.checkpoint_sink(json.dumps(doc))  # written atomically, in the run's own folder

    def _restore(self, comps, doc: dict) -> int:
        """Load a checkpoint whose schema the caller has checked (``checkpoint.check``, as
        ``resume_run`` does before reading any file), after the checks that need this run's
        wiring; a misfit is a ConfigError."""
        from cosim.errors import ConfigError

        s, path = self.scenario, self.checkpoint_path or Path("checkpoint.json")
        kinds = self._wiring.kinds()
        checkpoint.check_values(doc["outputs"], kinds, "outputs", path)
        checkpoint.check_values(doc["pending"], kinds, "pending", path, subset=True)
        if len(doc["manipulators"]) != len(self.manipulators):
            raise checkpoint.misfit(path, f"it holds {len(doc['manipulators'])} manipulators' "
                                    f"progress, this run has {len(self.manipulators)}")
        k_next = doc["k_next"]
        for m, p in zip(self.manipulators, doc["manipulators"], strict=True):
            problem = m.check_progress(p, s.start_time + (k_next - 1) * s.step)
            if problem:
                raise checkpoint.misfit(path, problem)
        for name, c in comps.items():
            blob = checkpoint.fmu_state(doc, name, path)
            sink, c.log_sink = c.log_sink, None  # a refused state must not touch fmu.log
            try:
                c.call(lambda c=c, blob=blob: c.load_state(blob))  # remembers a fatal status
            except Exception as exc:  # noqa: BLE001 - a damaged state is bad input, not a crash
                said = c.last_message() or str(exc).strip().splitlines()[0]
                raise ConfigError(f"{path}: component {name} refused its saved state ({said}); "
                                  "the checkpoint is damaged or from another version") from None
            finally:
                c.log_sink = sink
        self._wiring.load(doc["outputs"], doc["pending"])
        for m, p in zip(self.manipulators, doc["manipulators"], strict=True):
            m.restore(p)
        return k_next

    # --- events, rows, failures ----------------------------------------------------------------
    def _apply(self, comps: dict[str, Component], values: dict, t: float) -> None:
        """Set ``{(component, variable): value}`` (a manipulator's change) before the step."""
        by_comp: dict[str, dict[str, object]] = {}
        for (comp, var), value in values.items():
            by_comp.setdefault(comp, {})[var] = value
        for comp, values in by_comp.items():
            self._guard(comp, t, lambda c=comp, v=values: comps[c].call(lambda: comps[c].set(v)))
        self._wiring.forget_inputs()

    def _record(self, t: float) -> None:
        row = [t, *self._wiring.record(self._wiring.store)]
        for o in self.observers:
            o.row(row)

    @staticmethod
    def _guard(name: str, t: float, fn):
        try:
            return fn()
        except ComponentError:
            raise
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - any FMU failure stops the run with its reason
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ComponentError(name, t, reason) from exc

    def _explain(self, comps: dict[str, Component], failure: ComponentError) -> str:
        """The FMU's own logged message, if it left one, after fmpy's status text."""
        said = comps[failure.component].last_messages() if failure.component in comps else None
        reason = failure.reason.rstrip(".")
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


def _os_reason(exc: OSError) -> str:
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"
