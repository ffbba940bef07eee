"""One run: validate a scenario, run it, and write results, summary and plot; or run it in
memory (``simulate``)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import math
import platform
import signal
import threading
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from cosim import checkpoint, outdir
from cosim import options as run_options
from cosim.clock import Clock
from cosim.errors import ConfigError, OutputsLostError
from cosim.execution import ENDED, Checkpoints, Execution, Restore
from cosim.interface import STATUS_NAMES
from cosim.names import recorded_units
from cosim.observers import Collector, CSVWriter, Observer, Progress, ResultsTable, read_records
from cosim.plugins import plugin
from cosim.scenario import (
    Scenario,
    adjusted,
    algorithm_of,
    check_size,
    load_scenario,
    load_ssp_scenario,
)

MAX_LOG_LINE = 4000  # characters of one FMU message in fmu.log
MAX_LOG_BYTES = 100 << 20  # fmu.log's size; later messages are counted, not written
MAX_EARLY_LINES = 1000  # fmu.log lines kept in memory until the run's folder exists


# The distributions whose versions a run records, read by name: the one that installs cosim
# (pyproject.toml's [project] name), the FMI library and the FMUs' runtime. Asking which
# distribution installed cosim (importlib.metadata.packages_distributions) reads every
# installed distribution's file list: 0.3 to 0.7 s of each process.
DISTRIBUTIONS = ("lidar-esc", "fmpy", "pythonfmu", "numpy")


@functools.lru_cache(maxsize=1)
def _installed_versions() -> tuple:
    """They do not change during a process (a sweep's worker records them for every run)."""
    out = {"python": platform.python_version()}
    for name in DISTRIBUTIONS:
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # a source tree run without installing it
            out[name] = None
    return tuple(out.items())


def versions() -> dict:
    """The versions of Python and of the packages a run depends on."""
    return dict(_installed_versions())


STEP_GRACE_S = 2.0  # after Ctrl-C or SIGTERM, how long an in-process component's call may go on


@contextlib.contextmanager
def _stop_on_signals(execution: Execution):
    """SIGINT and SIGTERM ask the execution to stop after the current step (status
    'interrupted', results kept) instead of raising inside an FMU call. An in-process
    component's call that has not returned ``STEP_GRACE_S`` after the first signal, or when a
    second one comes, is interrupted where it is (``Interrupted``, raised only inside such a
    call): a hung ``do_step`` cannot keep the run. A native FMU's call runs no Python, so
    nothing can stop it from inside; the run ends when it returns."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from cosim.errors import Interrupted
    from cosim.python_component import in_call

    signals = []

    def overdue(frame) -> None:
        signal.setitimer(signal.ITIMER_REAL, STEP_GRACE_S)  # again, should it be swallowed
        if in_call(frame):
            raise Interrupted

    def request_stop(signum, frame):
        execution.stop_requested = True
        signals.append(signum)
        if len(signals) > 1:
            overdue(frame)
        else:
            signal.setitimer(signal.ITIMER_REAL, STEP_GRACE_S)

    handlers = {signal.SIGINT: request_stop, signal.SIGTERM: request_stop,
                signal.SIGALRM: lambda signum, frame: overdue(frame)}
    previous = {s: signal.signal(s, h) for s, h in handlers.items()}
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        for s, handler in previous.items():
            signal.signal(s, handler)


def resolved(s: Scenario, algorithm: str) -> dict:
    """summary.json's record of the scenario as it ran: every option (``cosim.options``) by its
    scenario file key, and what the file and the system set."""
    clock = Clock(s.start_time, s.step)
    return {
        "file": str(s.path), "system": str(s.system.path), "algorithm": algorithm,
        "start_time": s.start_time, "step": s.step,
        "steps": {k: clock.span(v) for k, v in s.steps.items()},
        "parameters": {f"{c}.{v}": val for (c, v), val in s.parameters.items()},
        "events": [{"t": e.t, "set": {f"{c}.{v}": val for (c, v), val in e.values.items()}}
                   for e in s.events],
        "metrics": s.metrics, "description": s.doc.get("description"),
        **run_options.recorded(s),
        "components": {n: {c.kind.name: c.kind.reference(c),
                           "parameters": c.parameters}
                       for n, c in s.system.components.items()},
    }


def _load_archive(path, options: dict) -> Scenario:
    """An SSP's or one FMU's scenario; takes the options it applies from ``options``."""
    stop_time = options.pop("stop_time", None)
    if stop_time is not None:
        run_options.number(stop_time, run_options.BY_NAME["stop_time"].where(stop_time, path))
    seed, system, swaps = (options.pop(k, None) for k in ("seed", "system", "swaps"))
    sets = options.pop("sets", None)
    if str(path).lower().endswith(".fmu"):  # one FMU, as ``fmpy simulate`` runs it
        from cosim.single_fmu import load_fmu_scenario

        if seed is not None or system is not None or swaps:
            raise ConfigError(f"{path}: one FMU has no seed, system or swaps; set its own "
                              "variables with --set VARIABLE=VALUE")
        # (its variables are named as in the FMU)
        return load_fmu_scenario(path, sets, stop_time, options.pop("record", None))
    if seed is not None:
        raise ConfigError(f"{path}: an SSP declares no seed parameter; set instance.seed "
                          "instead")
    if system is not None or swaps:
        raise ConfigError(f"{path}: an SSP holds its own system; it takes no other system "
                          "or swaps")
    return load_ssp_scenario(path, sets=sets, stop_time=stop_time)


def prepared(scenario: str | Path | Scenario, *, import_python: bool = True,
             **options) -> Scenario:
    """A scenario (a file, an SSP, one FMU or a loaded ``Scenario``) with ``options`` applied,
    each checked as if it had been in the file: the scenario's keywords of ``cosim.options``
    (``sets``: 'instance.variable=value' texts of tunable parameters, ``start_values``
    {'instance.variable': value} of any parameter, ``system`` another system file and
    ``swaps`` {instance: FMU path or 'python:module:Class'}, a file's only; then those with a
    check: ``seed``, ``stop_time``, ``record``, ...). ``import_python=False`` imports no
    ``python:`` module (``cosim.system.load_system``)."""
    options = run_options.keywords(options, run_options.scenario_names())
    start_values = options.pop("start_values", None)
    if isinstance(scenario, Scenario):
        if options.pop("system", None) is not None or options.pop("swaps", None):
            raise ConfigError(f"{scenario.path}: a loaded scenario has its system; pass the "
                              "scenario file to change it")
        return adjusted(scenario, start_values=start_values, **options)
    if str(scenario).lower().endswith((".fmu", ".ssp", ".ssd")):
        loaded = _load_archive(scenario, options)
        return adjusted(loaded, start_values=start_values, **options)
    return adjusted(load_scenario(scenario, import_python=import_python, **options),
                    start_values=start_values)


class SimulationFailedError(RuntimeError):
    """``simulate`` ended before the stop time; ``results`` holds the rows up to the end."""

    def __init__(self, status: str, failure: dict | None, results: dict) -> None:
        who = (failure or {}).get("component") or (failure or {}).get("observer")
        where = (f"{who} failed at t={failure['time_s']:g} s: {failure['reason']}"
                 if failure else status)
        super().__init__(where)
        self.status, self.failure, self.results = status, failure, results


def simulate(scenario: str | Path | Scenario, *, algorithm: str | None = None,
             observers=(), instances=None, manipulators=(), **options) -> dict:
    """Run a scenario (a file, an SSP, one FMU or a loaded ``Scenario``) in memory, writing
    nothing; returns {'time' or 'instance.variable': numpy array}. ``options`` are the
    scenario's of ``cosim.options`` (``prepared``'s). A run that does not complete (or that an
    observer stops) raises ``SimulationFailedError`` carrying the results so far."""
    scenario = prepared(scenario, **options)
    collector = Collector()
    execution = Execution(scenario, algorithm_of(scenario, algorithm),
                          observers=[collector, *observers], instances=instances,
                          manipulators=manipulators)
    result = execution.run()
    if result.status != "completed":
        raise SimulationFailedError(result.status, result.failure, collector.arrays())
    return collector.arrays()


def check_checkpoint_every(scenario: Scenario, every: float) -> None:
    """Checkpoints every ``every`` simulated seconds fit the run and its components."""
    where = run_options.BY_NAME["checkpoint_every"].where(every, scenario.path)
    span = scenario.stop_time - scenario.start_time
    if isinstance(every, bool) or not isinstance(every, int | float) or not 0 < every <= span:
        raise ConfigError(f"{where}: must be positive and at most the run's {span:g} s")
    Clock(scenario.start_time, scenario.step).whole_steps(every, where)
    for name, c in scenario.system.components.items():
        cs = c.model.coSimulation
        if not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate):
            raise ConfigError(f"{where}: component {name} ({c.label}) cannot save its state "
                              "(its modelDescription does not declare canGetAndSetFMUstate "
                              "and canSerializeFMUstate); run without checkpoints")


def run_scenario(path: str | Path, out: str | Path, *, algorithm: str | None = None,
                 checkpoint_every: float | None = None, allow_large: bool = False,
                 plot: bool = True, progress: bool = True, instances=None, observers=(),
                 overwrite: bool = False, **options) -> dict:
    """Run one scenario into ``out``; returns the summary (its 'status' says how it ended).

    With ``checkpoint_every`` (simulated seconds) the run saves ``out/checkpoint.json``
    (every component's serialized state and the master's) so that ``resume_run(out)`` can
    continue it after a crash or a kill. ``instances`` (an ``InstancePool``) lends instances
    that outlive the run, for many runs in one process. ``observers`` see the run next to the
    results file. A folder holding an earlier run is refused unless ``overwrite``, which
    removes that run's files first; a folder another run is writing is always refused. A run
    of more than ``LARGE_STEPS`` steps or ``LARGE_BYTES`` of results needs ``allow_large``.
    ``algorithm`` (default: a session file's own, else Gauss-Seidel) names the step algorithm.
    ``options`` are the scenario's of ``cosim.options`` (``prepared``'s).
    """
    out = Path(out)
    outdir.check_fresh(out, overwrite)  # cheap, before loading anything
    scenario = prepared(path, **options)
    algorithm = algorithm_of(scenario, algorithm)
    check_size(scenario, allow_large)
    if checkpoint_every is not None:
        check_checkpoint_every(scenario, checkpoint_every)
        checkpoint.key()  # the sealing key exists and is this account's, before the run starts
    how = invocation(path, plot=plot, algorithm=algorithm, checkpoint_every=checkpoint_every,
                     allow_large=allow_large, **options)
    return run_loaded(scenario, out, how, progress, instances, observers, overwrite)


def invocation(path: str | Path, *, plot: bool = True, **options) -> dict:
    """run.json's record of ``run_scenario``'s arguments (``options``: those of
    ``cosim.options``): how to run the scenario again."""
    run_options.keywords(options, run_options.BY_NAME)
    return {"scenario": str(Path(path).resolve()), "plot": plot,
            **run_options.to_invocation(options)}


def run_loaded(scenario: Scenario, out: str | Path, invocation: dict, progress: bool = False,
               instances=None, observers=(), overwrite: bool = False,
               root: str | Path | None = None, manipulators=()) -> dict:
    """Run an already loaded scenario; ``invocation`` goes to run.json (how to run it again).
    ``root``: a folder above ``out`` (a sweep's) from which ``out`` is opened link by link;
    ``manipulators`` change the run after the scenario's own events."""
    out = Path(out)
    outdir.check_path(out)
    return _execute(scenario, out, invocation, progress, CSVWriter(),
                    instances=instances, observers=observers, overwrite=overwrite, root=root,
                    manipulators=manipulators)


def resume_run(out: str | Path, progress: bool = True) -> dict:
    """Continue a run from its last checkpoint; the results equal an uninterrupted run.

    What runs comes only from the checkpoint's own record (sealed with this account's key,
    ``cosim.checkpoint``): the scenario, system, component and input files it names, each
    checked against its digest before any FMU is loaded or any python: module imported.
    Everything is checked before a file changes: the seal, run.json against the record, the
    checkpoint's schema and its fit, and the rows results.csv must hold."""
    out = Path(out)
    fix = "run the scenario again, overwriting this run"
    ended = _ended_summary(out)
    if ended is not None:  # nothing to continue: say so, change nothing
        return {**ended, "resumed": False}
    for name in ("run.json", "checkpoint.json"):
        if not (out / name).is_file():
            raise ConfigError(f"{out}: no checkpoint to resume ({name} is missing; run with "
                              "checkpoints)")
    with outdir.OutDir(out, flag="resume").lock() as claimed:
        folder = claimed.folder
        folder.refuse_links()
        path = out / "checkpoint.json"
        doc = checkpoint.read_json(folder, "checkpoint.json", "checkpoint", fix)
        invocation = checkpoint.check_sealed(doc, path)
        checkpoint.same_invocation(
            checkpoint.read_json(folder, "run.json", "run.json", fix), invocation,
            out / "run.json")
        checkpoint.check_unchanged_code(doc, path)  # before a system imports its classes
        scenario = prepared(invocation["scenario"], **run_options.of_invocation(
            invocation, run_options.scenario_names()))
        check_size(scenario, invocation["allow_large"])
        fingerprint = checkpoint.fingerprint(
            scenario, resolved(scenario, invocation["algorithm"]), invocation)
        # The fields that say what to read are checked before anything is read, and the
        # files that say what to run before any FMU is loaded.
        checkpoint.check(doc, path, n_steps=scenario.n_steps, t0=scenario.start_time,
                         h=scenario.step, columns=[f"{c}.{v}" for c, v in scenario.record],
                         fingerprint_now=fingerprint,
                         components=list(scenario.system.components),
                         output_every=scenario.output_every)
        _check_kept_rows(folder, doc, path)
        return _execute(scenario, out, invocation, progress, CSVWriter(keep_rows=doc["rows"]),
                        resumed=True, restore=Restore(doc, path), fingerprint=fingerprint,
                        folder=folder)


def _ended_summary(out: Path) -> dict | None:
    """The summary of a run in ``out`` that ended normally (completed, terminated, stopped)."""
    from cosim.safefs import Folder

    try:
        with Folder.open(out) as folder:
            doc = checkpoint.read_json(folder, "summary.json", "summary", "")
    except (ConfigError, OSError):
        return None
    return doc if doc.get("status") in ENDED else None


def _check_kept_rows(folder, doc: dict, path: Path) -> None:
    """The rows before the checkpoint (whose schema ``checkpoint.check`` passed), checked
    against its digest of them."""
    name = "results.csv"
    rows, saved = doc["rows"], doc["files"].get(name)
    if not isinstance(saved, dict) or saved.get("rows") != rows:
        raise checkpoint.misfit(path, f"it does not record the {name} rows it follows")
    try:
        with folder.open_file(name, "rb") as fh:
            records = read_records(fh, rows + 1)
    except OSError as exc:
        raise checkpoint.misfit(path, f"{folder.path / name} cannot be read ({exc.strerror})"
                                ) from None
    if len(records) < rows + 1 or not records[-1].endswith(b"\n"):
        raise checkpoint.misfit(path, f"{folder.path / name} holds fewer than the {rows} whole "
                                "rows it follows")
    if hashlib.sha256(b"".join(records)).hexdigest() != saved.get("sha256"):
        raise checkpoint.misfit(path, f"the first {rows} rows of {folder.path / name} differ "
                                "from those it was written after")


class _SummaryReservation(Observer):
    """Once the run is known to start (a resumed checkpoint accepted too), summary.json says
    'running' and holds the space its final version needs on a full disk."""

    def __init__(self) -> None:
        self.folder = None  # the run's folder, bound once it is claimed

    def start(self, columns: list[str], n_steps: int) -> None:
        outdir.reserve(self.folder, "summary.json", json.dumps({"status": "running"}))


class FMULog:
    """``DIR/fmu.log``: every FMU message, one line each (time, instance, status, category),
    opened at the first message, so a quiet run writes no file. Messages logged before the
    run's folder exists (during initialization) wait in memory, at most ``MAX_EARLY_LINES``.
    A line holds at most ``MAX_LOG_LINE`` characters of a message, and the file at most
    ``MAX_LOG_BYTES``."""

    def __init__(self, folder=None, append: bool = False, name: str = "fmu.log") -> None:
        self.folder, self.name, self.append, self._fh = folder, name, append, None
        self.on_create = None  # called with the name once the file is created
        self.broken = False  # a write failed (a full disk): the run goes on without the log
        self.written, self.left_out = 0, 0
        self._early: list[str] = []

    def bind(self, folder) -> None:
        """The run's folder is claimed: the messages so far go to its fmu.log."""
        self.folder = folder
        early, self._early = self._early, []
        for line in early:
            self._write(line)

    def __call__(self, t: float, name: str, status: int, category: str, text: str) -> None:
        if self.broken:
            return
        label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        if len(text) > MAX_LOG_LINE:
            text = f"{text[:MAX_LOG_LINE]} ... ({len(text)} characters)"
        line = f"t={t:.9g} {name} {label} [{category}] {text}\n"
        if self.folder is None:
            if len(self._early) < MAX_EARLY_LINES:
                self._early.append(line)
            else:
                self.left_out += 1
            return
        self._write(line)

    def _write(self, line: str) -> None:
        if self.broken:
            return
        if self.written >= MAX_LOG_BYTES:
            self.left_out += 1
            return
        try:  # called from inside an FMU's logger callback: nothing may escape
            if self._fh is None:
                reopen = self.append and self.folder.is_file(self.name)
                if self.on_create is not None and not reopen:
                    self.on_create(self.name)
                self._fh = (self.folder.open_file(self.name, "a") if reopen
                            else self.folder.create(self.name))
            self._fh.write(line)
            self.written += len(line)
        except (OSError, ConfigError):  # ConfigError: run.json could not be read back
            self.broken = True

    def close(self) -> None:
        if self._fh is not None:
            with contextlib.suppress(OSError):
                if self.left_out:
                    self._fh.write(f"fmu.log reached its bound; {self.left_out} further "
                                   "messages are not in it\n")
                self._fh.close()
            self._fh = None


def _execute(scenario: Scenario, out: Path, invocation: dict, progress: bool,
             writer: CSVWriter, resumed: bool = False, instances=None, observers=(),
             overwrite: bool = False, restore: Restore | None = None,
             fingerprint: dict | None = None, folder=None, root=None,
             manipulators=()) -> dict:
    """Initialize (bad input is refused before any file exists), claim the folder (a new run)
    or keep its lock (a resume: ``folder`` is the locked one), run, and write the summary and
    plot. Every file is opened in the locked folder (``cosim.safefs``), never through a link."""
    algorithm = invocation.get("algorithm", "gauss-seidel")
    log = FMULog(append=resumed)
    checkpoints = None
    reservation = _SummaryReservation()
    if invocation.get("checkpoint_every"):
        checkpoints = Checkpoints(invocation["checkpoint_every"], out / "checkpoint.json",
                                  fingerprint or checkpoint.fingerprint(
                                      scenario, resolved(scenario, algorithm), invocation),
                                  lambda text: _write_own(reservation.folder,
                                                          "checkpoint.json", text))
    observers = [reservation, writer, *observers, *([Progress()] if progress else [])]
    execution = Execution(scenario, algorithm, observers=observers, instances=instances,
                          log_sink=log, checkpoints=checkpoints, restore=restore,
                          manipulators=list(manipulators))
    with contextlib.ExitStack() as held:  # the folder stays claimed until the summary is in
        with execution, _stop_on_signals(execution):  # Ctrl-C must not land inside an FMU
            execution.initialize()
            if execution.stop_requested:
                raise KeyboardInterrupt
            if folder is None:  # a new run: the folder is claimed once the scenario initialized
                folder = held.enter_context(outdir.OutDir(out, root=root).claim(overwrite)).folder
                outdir.mark_run(folder, invocation)
            # (a resume: resume_run holds the folder's lock already)
            result = _run_logged(execution, log, folder, writer, reservation)
        return _finish(scenario, folder, invocation, execution, result)


def _run_logged(execution: Execution, log: FMULog, folder, writer: CSVWriter,
                reservation: _SummaryReservation):
    writer.bind(folder)
    reservation.folder = folder
    log.on_create = lambda name: outdir.created(folder, name)
    log.bind(folder)
    try:
        return execution.run()
    finally:
        log.close()


def _finish(scenario: Scenario, folder, invocation: dict, execution: Execution,
            result) -> dict:
    """The summary and plot, from the results file read back in the locked folder: the run
    keeps no rows in memory, so its memory does not grow with its length."""
    out = folder.path
    summary = {"status": result.status, "seed": scenario.seed,
               "wall_time_s": result.wall_time_s, "steps_done": result.steps_done,
               "failure": result.failure, "applied": result.applied,
               "scenario": resolved(scenario, execution.algorithm.name),
               "versions": versions(), "units": recorded_units(scenario), "metrics": {}}
    table = (ResultsTable(out / "results.csv", lambda: folder.open_file("results.csv"))
             if scenario.metrics and folder.is_file("results.csv") else None)
    extension = plugin(scenario.metrics) if table is not None and len(table) else None
    if extension:
        summary["metrics"] = extension.metrics(table, scenario, result.applied)
    try:
        folder.write_atomic("summary.json", strict_json(summary) + "\n")
    except OSError as exc:
        f = result.failure
        ended = (f"{result.status} ({f.get('component') or f.get('observer')} at "
                 f"t={f['time_s']:g} s: {f['reason']})" if f else result.status)
        raise OutputsLostError(f"the run {ended}; {out / 'summary.json'} could not be written "
                               f"({exc.strerror}); the rows so far are in "
                               f"{out / 'results.csv'}") from None
    disk_failed = (result.failure or {}).get("component") == "master"
    if extension and invocation.get("plot", True) and not disk_failed:
        png = io.BytesIO()
        extension.plot(table, png, summary)
        _write_own(folder, "plot.png", png.getvalue())
    return summary


def _write_own(folder, name: str, data: str | bytes) -> None:
    """A file of the run, listed in its run.json, then written atomically."""
    outdir.created(folder, name)
    folder.write_atomic(name, data)


def strict_json(doc, indent: int | None = 2) -> str:
    """JSON that any parser reads: NaN and infinities become null (RFC 8259 has neither)."""
    try:  # the common case, without copying the document
        return json.dumps(doc, indent=indent, allow_nan=False)
    except ValueError:
        return json.dumps(_finite(doc), indent=indent, allow_nan=False)


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
