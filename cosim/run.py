"""One run: validate a scenario, run it, and write results, summary and plot; or run it in
memory (``simulate``)."""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import math
import platform
import signal
import threading
from importlib.metadata import version
from pathlib import Path

from cosim import checkpoint, outdir
from cosim.component import STATUS_NAMES
from cosim.errors import ConfigError, OutputsLostError
from cosim.execution import Execution
from cosim.observers import Collector, CSVWriter, Observer, Progress, read_records
from cosim.plugins import plugin
from cosim.scenario import Scenario, check_size, load_scenario, load_ssp_scenario

MAX_LOG_LINE = 4000  # characters of one FMU message in fmu.log
MAX_LOG_BYTES = 100 << 20  # fmu.log's size; later messages are counted, not written


@functools.lru_cache(maxsize=1)
def _installed_versions() -> tuple:
    """Scanning the installed distributions costs 0.3 s; they do not change during a process."""
    return tuple(_scan_versions().items())


def versions() -> dict:
    """The versions of Python and of the packages a run depends on."""
    return dict(_installed_versions())


def _scan_versions() -> dict:
    out = {"python": platform.python_version()}
    from importlib.metadata import packages_distributions

    own = packages_distributions().get("cosim", [])  # the distribution that installed us
    for pkg in (*own, "fmpy", "pythonfmu", "numpy"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # noqa: BLE001 - a missing distribution is not worth failing a run for
            out[pkg] = None
    return out


@contextlib.contextmanager
def _stop_on_signals(execution: Execution):
    """SIGINT and SIGTERM ask the execution to stop after the current step (status
    'interrupted', results kept) instead of raising inside an FMU call."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request_stop(signum, frame):
        execution.stop_requested = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def resolved(s: Scenario, algorithm: str) -> dict:
    return {
        "file": str(s.path), "system": str(s.system.path), "algorithm": algorithm,
        "start_time": s.start_time, "stop_time": s.stop_time, "step": s.step,
        "steps": {k: v * s.step for k, v in s.steps.items()},
        "parameters": {f"{c}.{v}": val for (c, v), val in s.parameters.items()},
        "events": [{"t": e.t, "set": {f"{c}.{v}": val for (c, v), val in e.values.items()}}
                   for e in s.events],
        "seed": s.seed, "metrics": s.metrics,
        "components": {n: {"fmu": str(c.fmu), "parameters": c.parameters}
                       for n, c in s.system.components.items()},
    }


def _load(path, sets, seed, stop_time) -> Scenario:
    if stop_time is not None and not (isinstance(stop_time, (int, float))
                                      and math.isfinite(stop_time)):
        raise ConfigError(f"--stop-time must be a finite number of seconds, got {stop_time}")
    if str(path).endswith(".ssp"):
        if seed is not None:
            raise ConfigError(f"{path}: an SSP declares no seed parameter; use --set "
                              "instance.seed=N")
        return load_ssp_scenario(path, sets=sets, stop_time=stop_time)
    return load_scenario(path, sets=sets, seed=seed, stop_time=stop_time)


class SimulationFailedError(RuntimeError):
    """``simulate`` ended before the stop time; ``results`` holds the rows up to the end."""

    def __init__(self, status: str, failure: dict | None, results: dict) -> None:
        where = (f"{failure['component']} failed at t={failure['time_s']:g} s: "
                 f"{failure['reason']}" if failure else status)
        super().__init__(where)
        self.status, self.failure, self.results = status, failure, results


def simulate(scenario: str | Path | Scenario, sets: list[str] | None = None,
             seed: int | None = None, stop_time: float | None = None,
             algorithm="gauss-seidel", observers=(), instances=None,
             manipulators=None) -> dict:
    """Run a scenario (a file, an SSP or a loaded ``Scenario``) in memory, writing nothing;
    returns {'time' or 'instance.variable': numpy array}. A run that does not complete raises
    ``SimulationFailedError`` carrying the results so far."""
    if not isinstance(scenario, Scenario):
        scenario = _load(scenario, sets, seed, stop_time)
    collector = Collector()
    execution = Execution(scenario, algorithm, observers=[collector, *observers],
                          instances=instances, manipulators=manipulators)
    result = execution.run()
    if result.status != "completed":
        raise SimulationFailedError(result.status, result.failure, collector.arrays())
    return collector.arrays()


def run_scenario(path: str | Path, out: str | Path, sets: list[str] | None = None,
                 seed: int | None = None, stop_time: float | None = None,
                 algorithm: str = "gauss-seidel", progress: bool = True,
                 plot: bool = True, checkpoint_every: float | None = None,
                 instances=None, observers=(), overwrite: bool = False,
                 allow_large: bool = False) -> dict:
    """Run one scenario into ``out``; returns the summary (its 'status' says how it ended).

    With ``checkpoint_every`` (simulated seconds) the run saves ``out/checkpoint.json``
    (every FMU's serialized state and the master's) so that ``resume_run(out)`` can continue
    it after a crash or a kill. ``instances`` (an ``InstancePool``) lends FMU instances that
    outlive the run, for many runs in one process. ``observers`` see the run next to the
    results file. A folder holding an earlier run is refused unless ``overwrite``, which
    removes that run's files first; a folder another run is writing is always refused. A run
    of more than ``LARGE_STEPS`` steps or ``LARGE_BYTES`` of results needs ``allow_large``.
    """
    out = Path(out)
    outdir.check_fresh(out, overwrite)  # cheap, before loading anything
    scenario = _load(path, sets, seed, stop_time)
    check_size(scenario, allow_large)
    if checkpoint_every is not None:
        span, h = scenario.stop_time - scenario.start_time, scenario.step
        if not 0 < checkpoint_every <= span:
            raise ConfigError(f"--checkpoint-every must be positive and at most the run's "
                              f"{span:g} s, got {checkpoint_every:g}")
        if abs(checkpoint_every / h - round(checkpoint_every / h)) > 1e-9:
            raise ConfigError(f"--checkpoint-every must be a whole number of steps of {h:g} s, "
                              f"got {checkpoint_every:g}")
        for name, c in scenario.system.components.items():
            cs = c.model.coSimulation
            if not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate):
                raise ConfigError(f"--checkpoint-every: component {name} ({c.fmu.name}) cannot "
                                  "save its state (its modelDescription does not declare "
                                  "canGetAndSetFMUstate and canSerializeFMUstate); run without "
                                  "--checkpoint-every")
        checkpoint.key()  # the sealing key exists and is this account's, before the run starts
    invocation = {"scenario": str(Path(path).resolve()), "sets": list(sets or []),
                  "seed": seed, "stop_time": stop_time, "algorithm": algorithm,
                  "checkpoint_every": checkpoint_every, "plot": plot,
                  "allow_large": allow_large}
    return run_loaded(scenario, out, invocation, progress, instances, observers, overwrite)


def run_loaded(scenario: Scenario, out: str | Path, invocation: dict, progress: bool = False,
               instances=None, observers=(), overwrite: bool = False,
               root: str | Path | None = None) -> dict:
    """Run an already loaded scenario; ``invocation`` goes to run.json (how to run it again).
    ``root``: a folder above ``out`` (a sweep's) from which ``out`` is opened link by link."""
    out = Path(out)
    outdir.check_path(out)
    execution = Execution(scenario, invocation.get("algorithm", "gauss-seidel"),
                          instances=instances)
    with _stop_on_signals(execution):  # Ctrl-C must not land inside an FMU's Python code
        execution.preflight()
    if execution.stop_requested:
        raise KeyboardInterrupt
    # The folder is created and claimed only once the scenario is known to be valid.
    with outdir.OutDir(out, root=root).claim(overwrite) as claimed:
        folder = claimed.folder
        outdir.mark_run(folder, invocation)
        return _execute(execution, folder, invocation, progress, CSVWriter(folder),
                        observers=observers)


def resume_run(out: str | Path, progress: bool = True) -> dict:
    """Continue a run from its last checkpoint; the results equal an uninterrupted run.

    What runs comes only from the checkpoint's own record (sealed with this account's key,
    ``cosim.checkpoint``): the scenario, system and FMU files it names, each checked against
    its digest before any FMU is loaded. Everything is checked before a file changes: the
    seal, run.json against the record, the checkpoint's schema and its fit, and the rows
    results.csv must hold."""
    out = Path(out)
    fix = "run the scenario again with --overwrite"
    for name in ("run.json", "checkpoint.json"):
        if not (out / name).is_file():
            raise ConfigError(f"{out}: no checkpoint to resume ({name} is missing; run with "
                              "--checkpoint-every)")
    with outdir.OutDir(out, flag="resume").lock() as claimed:
        folder = claimed.folder
        folder.refuse_links()
        path = out / "checkpoint.json"
        doc = checkpoint.read_json(folder, "checkpoint.json", "checkpoint", fix)
        invocation = checkpoint.check_sealed(doc, path)
        checkpoint.same_invocation(
            checkpoint.read_json(folder, "run.json", "run.json", fix), invocation,
            out / "run.json")
        scenario = _load(invocation["scenario"], invocation["sets"], invocation["seed"],
                         invocation["stop_time"])
        execution = Execution(scenario, invocation["algorithm"])
        execution.restore = doc
        execution.checkpoint_path = path  # named in errors
        execution.fingerprint = checkpoint.fingerprint(
            scenario, resolved(scenario, execution.algorithm.name), invocation)
        # The fields that say what to read are checked before anything is read, and the
        # files that say what to run before any FMU is loaded.
        checkpoint.check(doc, path, n_steps=scenario.n_steps,
                         t0=scenario.start_time, h=scenario.step, columns=execution.columns,
                         fingerprint_now=execution.fingerprint,
                         components=list(scenario.system.components))
        preload = _kept_rows(folder, doc, path, bool(scenario.metrics))
        writer = CSVWriter(folder, keep_rows=doc["rows"])
        return _execute(execution, folder, invocation, progress, writer, preload)


def _kept_rows(folder, doc: dict, path: Path, keep: bool) -> list[list]:
    """The rows before the checkpoint (whose schema ``checkpoint.check`` passed), checked
    against its digest of them; returned (as numbers, a String as NaN) only if ``keep``."""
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
    if not keep:
        return []
    text = b"".join(records[1:]).decode("utf-8", errors="replace")
    return [[_number(v) for v in cells] for cells in csv.reader(io.StringIO(text))]


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


class _SummaryReservation(Observer):
    """Once the run is known to start (a resumed checkpoint accepted too), summary.json says
    'running' and holds the space its final version needs on a full disk."""

    def __init__(self, folder) -> None:
        self.folder = folder

    def start(self, columns: list[str], n_steps: int) -> None:
        outdir.reserve(self.folder, "summary.json", json.dumps({"status": "running"}))


class FMULog:
    """``DIR/fmu.log``: every FMU message, one line each (time, instance, status, category),
    opened at the first message, so a quiet run writes no file. A line holds at most
    ``MAX_LOG_LINE`` characters of a message, and the file at most ``MAX_LOG_BYTES``."""

    def __init__(self, folder, append: bool = False, name: str = "fmu.log") -> None:
        self.folder, self.name, self.append, self._fh = folder, name, append, None
        self.broken = False  # a write failed (a full disk): the run goes on without the log
        self.written, self.left_out = 0, 0

    def __call__(self, t: float, name: str, status: int, category: str, text: str) -> None:
        if self.broken:
            return
        if self.written >= MAX_LOG_BYTES:
            self.left_out += 1
            return
        label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        if len(text) > MAX_LOG_LINE:
            text = f"{text[:MAX_LOG_LINE]} ... ({len(text)} characters)"
        try:  # called from inside an FMU's logger callback: nothing may escape
            if self._fh is None:
                self._fh = (self.folder.open_file(self.name, "a")
                            if self.append and self.folder.is_file(self.name)
                            else self.folder.create(self.name))
            line = f"t={t:.9g} {name} {label} [{category}] {text}\n"
            self._fh.write(line)
            self.written += len(line)
        except OSError:
            self.broken = True

    def close(self) -> None:
        if self._fh is not None:
            with contextlib.suppress(OSError):
                if self.left_out:
                    self._fh.write(f"fmu.log reached {MAX_LOG_BYTES >> 20} MB; "
                                   f"{self.left_out} further messages are not in it\n")
                self._fh.close()
            self._fh = None


def _execute(execution: Execution, folder, invocation: dict, progress: bool,
             writer: CSVWriter, preload: list | None = None, observers=()) -> dict:
    scenario, out = execution.scenario, folder.path
    log = FMULog(folder, append=preload is not None)
    execution.log_sink = log
    collector = Collector() if bool(scenario.metrics) else None
    execution.observers = [_SummaryReservation(folder), writer,
                           *([collector] if collector is not None else []), *observers]
    if progress:
        execution.observers.append(Progress())
    if invocation.get("checkpoint_every"):
        execution.checkpoint_every = invocation["checkpoint_every"]
        execution.checkpoint_path = out / "checkpoint.json"
        execution.checkpoint_sink = lambda text: folder.write_atomic("checkpoint.json", text)
        if execution.fingerprint is None:
            execution.fingerprint = checkpoint.fingerprint(
                scenario, resolved(scenario, execution.algorithm.name), invocation)
    with _stop_on_signals(execution):
        try:
            result = execution.run()
        finally:
            log.close()
    if collector is not None and preload:
        collector.prepend(preload)
    out_of_memory = (result.failure or {}).get("reason", "").startswith("out of memory")
    if out_of_memory and collector is not None:
        collector.clear()  # what is left of memory goes to writing the summary
    summary = {"status": result.status, "seed": scenario.seed,
               "wall_time_s": result.wall_time_s, "steps_done": result.steps_done,
               "failure": result.failure,
               "scenario": resolved(scenario, execution.algorithm.name),
               "versions": versions(), "metrics": {}}
    extension = plugin(scenario.metrics) if collector is not None and len(collector) else None
    if extension:
        summary["metrics"] = extension.metrics(collector.arrays(), scenario)
    try:
        folder.write_atomic("summary.json", json.dumps(summary, indent=2) + "\n")
    except OSError as exc:
        f = result.failure
        ended = (f"{result.status} ({f['component']} at t={f['time_s']:g} s: {f['reason']})"
                 if f else result.status)
        raise OutputsLostError(f"the run {ended}; {out / 'summary.json'} could not be written "
                               f"({exc.strerror}); the rows so far are in "
                               f"{out / 'results.csv'}") from None
    disk_failed = (result.failure or {}).get("component") == "master"
    if extension and invocation.get("plot", True) and not disk_failed:
        png = io.BytesIO()
        extension.plot(collector.arrays(), png, scenario)
        folder.write_atomic("plot.png", png.getvalue())
    return summary
