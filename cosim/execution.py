"""The execution: owns the time loop, the FMU instances, the algorithm and the observers.

Step semantics (fixed step h, communication points t_k = t0 + k h):

* **gauss-seidel** (default): components step one after the other in ``step_order`` (the
  dependency order of the connections; a cycle is broken at the component listed first). Before
  its step, each component's inputs are set from the outputs as they are *now*: components
  earlier in the order have already stepped to t_k + h, later ones are still at t_k.
* **jacobi**: every component's inputs are set from the outputs at t_k, then all step.
* A component with its own step m h (m macro steps) steps at t_k with k divisible by m and
  publishes its outputs at t_k + m h; in between, others read its previous outputs.

Events (manipulators) apply before the step at the first t_k >= t_event. A row is recorded at
t0 after initialization and at every t_k + h after the step.
"""

from __future__ import annotations

import base64
import contextlib
import ctypes
import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fmpy import extract, fmi2
from fmpy.fmi2 import FMU2Slave

from cosim.scenario import Scenario
from cosim.system import step_order

ALGORITHMS = ("gauss-seidel", "jacobi")


class ComponentError(RuntimeError):
    def __init__(self, component: str, t: float, reason: str) -> None:
        super().__init__(f"{component} failed at t={t:g} s: {reason}")
        self.component, self.t, self.reason = component, t, reason


_CALLBACKS: list = []


def _message_keeper(messages: list[str]):
    """An FMI logger that keeps the messages of fmi2Discard, fmi2Error and fmi2Fatal."""

    def log(component, instance, status, category, message) -> None:
        if status >= 2:
            text = message.decode(errors="replace") if message else ""
            messages.append(" - ".join(line.strip() for line in text.splitlines() if line.strip()))

    return log


class Component:
    """One FMU instance with value references grouped by type."""

    _GET = {"Real": "getReal", "Integer": "getInteger", "Enumeration": "getInteger",
            "Boolean": "getBoolean", "String": "getString"}
    _SET = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
            "Boolean": "setBoolean", "String": "setString"}

    def __init__(self, spec, workdir: str) -> None:
        self.name = spec.name
        self.spec = spec
        md = spec.model
        self.vars = {v.name: v for v in md.modelVariables}
        self.unzipdir = extract(str(spec.fmu), unzipdir=f"{workdir}/{spec.name}")
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=spec.name)
        self.instantiated = False
        self.messages: list[str] = []
        self.worst_status = 0  # the worst fmi2Status a call returned (2 discard .. 4 fatal)

    def call(self, fn):
        """Run an FMI call, remembering how badly it failed."""
        try:
            return fn()
        except Exception as exc:
            self.worst_status = max(self.worst_status, int(getattr(exc, "status", 3) or 3))
            raise

    def last_message(self) -> str | None:
        return self.messages[-1] if self.messages else None

    def set(self, values: dict[str, object]) -> None:
        by_type: dict[str, tuple[list, list]] = {}
        for var, value in values.items():
            v = self.vars[var]
            vrs, vals = by_type.setdefault(v.type, ([], []))
            vrs.append(v.valueReference)
            vals.append(value)
        for typ, (vrs, vals) in by_type.items():
            getattr(self.fmu, self._SET[typ])(vrs, vals)

    def get(self, names: list[str]) -> dict[str, object]:
        out: dict[str, object] = {}
        by_type: dict[str, list[str]] = {}
        for n in names:
            by_type.setdefault(self.vars[n].type, []).append(n)
        for typ, group in by_type.items():
            values = getattr(self.fmu, self._GET[typ])([self.vars[n].valueReference
                                                        for n in group])
            out.update(zip(group, values, strict=True))
        return out

    def initialize(self, t0: float, stop: float, parameters: dict[str, object]) -> None:
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(_message_keeper(self.messages))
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
        self.instantiated = True
        self.fmu.setupExperiment(startTime=t0, stopTime=stop)
        self.fmu.enterInitializationMode()
        if parameters:
            self.set(parameters)
        self.fmu.exitInitializationMode()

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


@dataclass
class RunResult:
    status: str  # completed | failed | interrupted
    wall_time_s: float
    steps_done: int
    failure: dict | None = None


class Execution:
    """Runs a scenario; observers get ``start(columns)``, ``row(values)`` and ``finish()``."""

    def __init__(self, scenario: Scenario, algorithm: str = "gauss-seidel",
                 observers: list | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
        self.scenario = scenario
        self.algorithm = algorithm
        self.observers = observers or []
        self.order = step_order(scenario.system)
        self.columns = [f"{c}.{v}" for c, v in scenario.record]
        self.stop_requested = False  # set from a signal handler: end cleanly after this step
        self.checkpoint_every: float | None = None  # simulated seconds between checkpoints
        self.checkpoint_path: Path | None = None
        self.restore: dict | None = None  # a checkpoint to continue from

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
        workdir = tempfile.mkdtemp(prefix="lidar_esc_check_")
        comps: dict[str, Component] = {}
        initial = self._initial_values()
        try:
            for name in self.order:
                comps[name] = Component(s.system.components[name], workdir)
                try:
                    comps[name].call(lambda n=name: comps[n].initialize(
                        s.start_time, s.stop_time, initial[n]))
                except Exception as exc:  # noqa: BLE001 - report what the FMU said
                    reason = comps[name].last_message() or str(exc).strip().splitlines()[0]
                    values = ", ".join(f"{k}={v!r}" for k, v in initial[name].items())
                    raise ConfigError(f"{s.path}: component {name} rejected its parameters "
                                      f"({values}): {reason}") from None
        finally:
            for c in comps.values():
                c.free()
            shutil.rmtree(workdir, ignore_errors=True)

    def run(self) -> RunResult:
        s = self.scenario
        workdir = tempfile.mkdtemp(prefix="lidar_esc_run_")
        comps: dict[str, Component] = {}
        start = time.perf_counter()
        k = 0
        status, failure = "completed", None
        try:
            for name in self.order:
                comps[name] = Component(s.system.components[name], workdir)
            initial = self._initial_values()
            for name in self.order:
                self._guard(name, s.start_time, lambda n=name: comps[n].call(
                    lambda: comps[n].initialize(s.start_time, s.stop_time, initial[n])))
            self._wire(comps)
            for o in self.observers:
                o.start(self.columns, s.n_steps)
            if self.restore is None:
                outputs = {n: self._read(comps[n], n, s.start_time) for n in self.order}
                self._record(s.start_time, outputs)
                first, pending, events = 0, {}, list(s.events)
            else:
                first, outputs, pending, events = self._restore(comps, self.restore)
            h = s.step
            every = round(self.checkpoint_every / h) if self.checkpoint_every else 0
            for k in range(first, s.n_steps):
                if self.stop_requested:
                    raise KeyboardInterrupt
                t = s.start_time + k * h
                while events and events[0].t <= t + 1e-9:
                    self._apply(comps, events.pop(0), t)
                snapshot = outputs if self.algorithm == "gauss-seidel" else {
                    n: dict(v) for n, v in outputs.items()}
                for name in self.order:
                    m = s.steps.get(name, 1)
                    if k % m:
                        continue
                    comps[name].set(self._inputs(name, snapshot))
                    self._guard(name, t, lambda n=name, m=m, t=t: comps[n].call(
                        lambda: self._do_step(comps[n], t, m * h)))
                    pending[name] = self._read(comps[name], name, t + m * h)
                    if m == 1 and self.algorithm == "gauss-seidel":
                        outputs[name] = pending.pop(name)
                # A component stepping over m macro steps publishes its outputs at t + m h.
                for name in [n for n in pending if (k + 1) % s.steps.get(n, 1) == 0]:
                    outputs[name] = pending.pop(name)
                self._record(t + h, outputs)
                if every and (k + 1) % every == 0 and k + 1 < s.n_steps:
                    self._checkpoint(comps, k + 1, outputs, pending, len(s.events) - len(events))
            k = s.n_steps
        except ComponentError as exc:
            status = "failed"
            failure = {"component": exc.component, "time_s": exc.t,
                       "reason": self._explain(comps, exc)}
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            for c in comps.values():
                c.free()
            shutil.rmtree(workdir, ignore_errors=True)
            for o in self.observers:
                o.finish()
        return RunResult(status, time.perf_counter() - start, k, failure)

    # --- checkpoints ---------------------------------------------------------------------------
    def _checkpoint(self, comps, k_next: int, outputs, pending, events_done: int) -> None:
        """Every FMU's serialized state plus the master's own, written atomically."""
        states = {}
        for name, c in comps.items():
            state = c.fmu.getFMUstate()
            states[name] = base64.b64encode(c.fmu.serializeFMUstate(state)).decode("ascii")
            c.fmu.freeFMUstate(state)
        for o in self.observers:
            getattr(o, "flush", lambda: None)()
        doc = {"k_next": k_next, "rows": k_next + 1, "outputs": outputs, "pending": pending,
               "events_done": events_done, "fmu_states": states}
        tmp = self.checkpoint_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc))
        os.replace(tmp, self.checkpoint_path)

    def _restore(self, comps, doc: dict):
        for name, c in comps.items():
            state = c.fmu.deSerializeFMUstate(base64.b64decode(doc["fmu_states"][name]))
            c.fmu.setFMUstate(state)
            c.fmu.freeFMUstate(state)
        events = list(self.scenario.events)[doc["events_done"]:]
        return doc["k_next"], doc["outputs"], doc["pending"], events

    # --- wiring -------------------------------------------------------------------------------
    def _wire(self, comps: dict[str, Component]) -> None:
        s = self.scenario
        self._in: dict[str, list[tuple[str, str, str]]] = {n: [] for n in comps}
        needed: dict[str, set[str]] = {n: set() for n in comps}
        for c in s.system.connections:
            self._in[c.dst].append((c.dst_var, c.src, c.src_var))
            needed[c.src].add(c.src_var)
        for comp, var in s.record:
            needed[comp].add(var)
        self._needed = {n: sorted(v) for n, v in needed.items()}

    def _inputs(self, name: str, outputs: dict) -> dict[str, object]:
        return {dst_var: outputs[src][src_var] for dst_var, src, src_var in self._in[name]}

    def _read(self, comp: Component, name: str, t: float) -> dict[str, object]:
        values = self._guard(name, t, lambda: comp.get(self._needed[name]))
        for var, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ComponentError(name, t, f"output {var} is {value}")
        return values

    @staticmethod
    def _do_step(comp: Component, t: float, h: float) -> None:
        comp.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def _apply(self, comps: dict[str, Component], event, t: float) -> None:
        by_comp: dict[str, dict[str, object]] = {}
        for (comp, var), value in event.values.items():
            by_comp.setdefault(comp, {})[var] = value
        for comp, values in by_comp.items():
            self._guard(comp, t, lambda c=comp, v=values: comps[c].set(v))

    def _record(self, t: float, outputs: dict) -> None:
        row = [t] + [outputs[c][v] for c, v in self.scenario.record]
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
        said = comps[failure.component].last_message() if failure.component in comps else None
        return f"{failure.reason}: {said}" if said and said not in failure.reason else \
            failure.reason
