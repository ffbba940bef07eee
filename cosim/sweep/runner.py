"""Run a sweep's runs on a Dask cluster, resumably, and summarize them.

By default it starts a ``LocalCluster`` of worker processes (one per core, one thread each);
``scheduler`` connects to a running ``dask scheduler`` and its workers instead. Dask does the
scheduling; this module only submits runs, records how each ended, and writes the summary.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import logging
import os
import signal
import sys
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from cosim import outdir
from cosim.errors import ConfigError, reason
from cosim.execution import ENDED
from cosim.observers import ProgressLine
from cosim.outdir import OutDir
from cosim.sweep import folder as sweep_folder
from cosim.sweep.scheduler import Scheduler, check_settings, session
from cosim.sweep.spec import RunPlan, Sweep, load_sweep
from cosim.sweep.worker import run_plan

#: a run whose worker died this many times is recorded as failed instead of retried again
ALLOWED_WORKER_DEATHS = 1


@dataclass
class SweepResult:
    sweep: Sweep
    out: Path
    outcomes: dict[str, dict]  # run_id -> outcome (status, failure, metrics, ...)
    ran: int  # runs executed by this invocation (the others were complete already)
    wall_time_s: float
    workers: int
    skipped: list[str] = field(default_factory=list)
    interrupted: bool = False

    def count(self, status: str) -> int:
        return sum(o["status"] == status for o in self.outcomes.values())

    def ended(self) -> int:
        """Runs that ended normally: completed, or stopped by a component (terminated)."""
        return sum(o["status"] in ENDED for o in self.outcomes.values())


class SweepProgress:
    """Runs done, failed and remaining, and the estimated time left, on the progress line."""

    def __init__(self, total: int, stream=None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.line = ProgressLine(total, stream)

    def update(self, ok: bool) -> None:
        self.done += ok
        self.failed += not ok
        finished = self.done + self.failed
        left = self.total - finished
        eta = self.line.elapsed() / finished * left if finished else float("nan")
        self.line.show(finished, f"{finished}/{self.total} done {self.done} failed "
                                 f"{self.failed} left {left} ETA {_clock(eta)}")


def _clock(seconds: float) -> str:
    if seconds != seconds:  # nan
        return "--"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}m{s:02d}s"


def _outcome_from_summary(run_id: str, summary: dict) -> dict:
    return {"run_id": run_id, "status": summary.get("status", "failed"),
            "failure": summary.get("failure"), "wall_time_s": summary.get("wall_time_s"),
            "metrics": summary.get("metrics") or {}}


@contextlib.contextmanager
def _sigint_ignored():
    """Ctrl-C is ignored meanwhile, here and in processes spawned meanwhile (an ignored signal
    survives their spawn). Used while workers start and while the sweep shuts down."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _local_client(workers: int | None):
    import dask
    from distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    # worker-saturation 1: a worker holds only the run it is running, so a worker that dies
    # counts against that run alone, not against runs merely queued on it.
    # Logs at CRITICAL only: what a run or a worker's death does is each run's outcome, in
    # summary.csv; a worker's own ERROR lines are tracebacks on the terminal (one whose
    # scheduler closed after Ctrl-C logs 'Failed to communicate with scheduler during
    # heartbeat' with its traceback, more often on a loaded machine).
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_WORKER_DEATHS,
                          "distributed.scheduler.worker-saturation": 1.0,
                          "logging.distributed": "critical"}):
        with warnings.catch_warnings(), _sigint_ignored():
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.CRITICAL)
        client = Client(cluster)
        try:
            # Workers that the nannies restart after a crash are spawned later, from this
            # process; the plug-in makes them ignore Ctrl-C too.
            client.register_plugin(IgnoreSigint())
            yield client
        finally:
            with _sigint_ignored():  # closing waits for the running runs; a 2nd Ctrl-C waits
                client.close()
                _close_cluster(cluster)


def _close_cluster(cluster) -> None:
    """Close the local cluster; a teardown race never fails a sweep whose runs are saved.

    A nanny still restarting a worker that a run crashed can make ``close`` raise
    (distributed's "can only join a started process"); every outcome is on disk by then.
    """
    try:
        cluster.close()
    except Exception as exc:  # noqa: BLE001 - teardown only, the results are already written
        print(f"note: the Dask cluster did not shut down cleanly ({type(exc).__name__}: "
              f"{exc}); the sweep's results are complete", file=sys.stderr)


class IgnoreSigint(WorkerPlugin):
    """A Dask worker plug-in: the worker process ignores SIGINT (only the sweep handles it)."""

    name = "cosim-ignore-sigint"

    def setup(self, worker) -> None:
        with contextlib.suppress(ValueError):  # not the process's main thread: nothing to do
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_count(client) -> int:
    return sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())


def _lost(plan: RunPlan, exc: BaseException) -> dict:
    """The outcome of a run whose task never returned (its worker crashed, for one)."""
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        why = ("its worker process died while running it, on every attempt Dask allowed "
               "(distributed.scheduler.allowed-failures): a crash inside an FMU or the "
               "interpreter")
    else:
        why = f"{type(exc).__name__}: {reason(exc)}"
    return {"run_id": plan.run_id, "status": "failed", "failure": {"reason": why},
            "wall_time_s": None, "metrics": {}}


def _record_failure(runs, plan: RunPlan, outcome: dict) -> None:
    """A failed run that left no final summary (none, or its 'running' placeholder) gets one,
    so resuming knows to retry it. A folder the run never made gets a run.json too, so that
    the retry (and --overwrite) knows the summary for the sweep's own."""
    if (sweep_folder.read_summary(runs, plan.run_id) or {}).get("status") not in (None,
                                                                                "running"):
        return
    doc = {"status": "failed", "failure": outcome["failure"], "sweep_run": plan.run_id,
           "axes": plan.axes, "parameters": plan.parameters, "seed": plan.seed, "metrics": {}}
    with contextlib.suppress(OSError, ConfigError), runs.sub(plan.run_id, create=True) as run:
        if not outdir.is_run_folder(run):
            outdir.mark_run(run, {"sweep_run": plan.run_id,
                                  "note": "written by the sweep: the run never started"})
        run.write_atomic("summary.json", json.dumps(doc, indent=2, default=str) + "\n")


def _run_on(client, sweep: Sweep, todo: list[RunPlan], out: Path, runs, outcomes: dict,
            bar: SweepProgress | None) -> bool:
    """Submit the runs and record each as it ends; returns True if Ctrl-C stopped it."""
    from distributed import as_completed

    # Task keys are unique to this invocation: two sweeps sharing a scheduler (and the same
    # run ids) must not share results, since each writes its own --out.
    token = uuid.uuid4().hex[:8]
    by_key = {}
    try:
        for plan in todo:
            fut = client.submit(run_plan, plan, str(sweep.base), sweep.stop_time, str(out),
                                algorithm=sweep.algorithm, key=f"run-{plan.run_id}-{token}",
                                pure=False)
            by_key[fut.key] = (plan, fut)
        for fut in as_completed([f for _, f in by_key.values()]):
            plan = by_key[fut.key][0]
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost run is recorded, not raised
                outcome = _lost(plan, exc)
            if outcome["status"] not in ENDED:
                _record_failure(runs, plan, outcome)
            outcomes[plan.run_id] = outcome
            if bar:
                bar.update(outcome["status"] in ENDED)
    except KeyboardInterrupt:  # keep what finished; the same command resumes the rest
        with _sigint_ignored(), contextlib.suppress(Exception):  # workers may be going too
            client.cancel([f for _, f in by_key.values()])
        return True
    return False


@dataclass(frozen=True)
class SweepJob:
    """One sweep file to run into ``out``; ``select`` keeps a subset of its runs."""

    path: str | Path
    out: str | Path
    select: Callable[[RunPlan], bool] | None = None


def run_sweep(path: str | Path, out: str | Path, workers: int | None = None,
              scheduler: str | Scheduler | None = None, progress: bool = True,
              plot: bool = True, overwrite: bool = False,
              allow_large: bool = False) -> SweepResult:
    """Run every run of the sweep that is not complete in ``out`` yet, then summarize all.

    Runs write results.csv and summary.json but no per-run plot (thousands of PNGs would cost
    more than the runs); ``plot`` is about the report's figures. ``out`` must be new, empty or
    an earlier sweep's; ``overwrite`` removes that sweep's files and runs first.
    """
    return run_sweeps([SweepJob(path, out)], workers, scheduler, progress, plot, overwrite,
                      allow_large)[0]


def _prepare(job: SweepJob, sweep: Sweep, folder, earlier: dict | None):
    if job.select is not None:
        sweep = dataclasses.replace(sweep, runs=[p for p in sweep.runs if job.select(p)])
    out = Path(job.out)
    runs = folder.sub(sweep_folder.RUNS, create=True)
    outcomes: dict[str, dict] = {}
    todo = []
    for plan in sweep.runs:
        summary = sweep_folder.read_summary(runs, plan.run_id)
        if summary and summary.get("status") in ENDED:
            outcomes[plan.run_id] = _outcome_from_summary(plan.run_id, summary)
        else:
            todo.append(plan)
    files = sweep_folder.own_files(earlier or {}) + ["summary.csv", "report.md"]
    sweep_folder.mark(folder, sweep_folder.record(sweep), files)
    for plan in todo:  # a retried run replaces its own files (run.json lists them), no others
        if runs.is_dir(plan.run_id):
            with runs.sub(plan.run_id) as run:
                if not run.try_lock():
                    raise ConfigError(f"{run.path}: another run is writing there; wait for "
                                      "it, then run the sweep again")
    return sweep, out, runs, outcomes, todo


def run_sweeps(jobs: list[SweepJob], workers: int | None = None,
               scheduler: str | Scheduler | None = None, progress: bool = True,
               plot: bool = True, overwrite: bool = False,
               allow_large: bool = False) -> list[SweepResult]:
    """Run several sweeps on one cluster, one after the other; a result per sweep. Each
    sweep's folder is locked for the whole call: a second sweep into it is refused. Nothing
    is written before the sweep files, Dask's settings and the scheduler (its security, its
    connection) are known to be good."""
    if isinstance(scheduler, str):
        scheduler = Scheduler(scheduler)
    # all valid (and within their sizes) before a folder exists
    loaded = [(job, load_sweep(job.path, allow_large=allow_large)) for job in jobs]
    check_settings()
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(session(scheduler)) if scheduler else None
        folders = {}
        for job in jobs:
            key = Path(job.out).resolve()
            if key not in folders:
                claimed = stack.enter_context(OutDir(key).lock())
                folders[key] = (claimed.folder,
                                sweep_folder.claim(claimed.folder, overwrite))
        prepared = [_prepare(job, sweep, *folders[Path(job.out).resolve()])
                    for job, sweep in loaded]
        for *_, runs, _, _ in prepared:
            stack.callback(runs.close)
        return _run_sweeps(prepared, [folders[Path(j.out).resolve()][0] for j in jobs],
                           workers, client, progress, plot)


def _run_sweeps(prepared, folders, workers, client, progress, plot) -> list[SweepResult]:
    """Run what is left to run, on ``client`` (a scheduler's) or a local cluster started
    only if anything is left."""
    start = time.perf_counter()
    n_workers, interrupted = 0, False
    total = sum(len(todo) for *_, todo in prepared)
    if total:
        bar = SweepProgress(total) if progress else None
        try:
            with contextlib.nullcontext(client) if client else _local_client(workers) as c:
                n_workers = _worker_count(c)
                for sweep, out, runs, outcomes, todo in prepared:
                    if todo and not interrupted:
                        interrupted = _run_on(c, sweep, todo, out, runs, outcomes, bar)
        except KeyboardInterrupt:  # while the cluster started or the client connected
            interrupted = True
    wall = time.perf_counter() - start
    return [_finish(sweep, out, runs, folder, outcomes, todo, wall, n_workers, interrupted,
                    plot)
            for (sweep, out, runs, outcomes, todo), folder in zip(prepared, folders,
                                                                   strict=True)]


def _finish(sweep: Sweep, out: Path, runs, folder, outcomes: dict, todo: list[RunPlan],
            wall: float, n_workers: int, interrupted: bool, plot: bool) -> SweepResult:
    for plan in todo:  # after Ctrl-C: runs that were running finished while the cluster closed
        if plan.run_id not in outcomes:
            summary = sweep_folder.read_summary(runs, plan.run_id)
            outcomes[plan.run_id] = (
                _outcome_from_summary(plan.run_id, summary)
                if summary and summary.get("status") in ENDED else
                {"run_id": plan.run_id, "status": "not run", "wall_time_s": None,
                 "failure": {"reason": "the sweep was interrupted"}, "metrics": {}})
    ran = {p.run_id for p in todo}
    finished = sum(outcomes[r]["status"] != "not run" for r in ran)
    result = SweepResult(sweep, out, {p.run_id: outcomes[p.run_id] for p in sweep.runs},
                         finished, wall, n_workers,
                         [p.run_id for p in sweep.runs if p.run_id not in ran], interrupted)
    write_summary_csv(result, folder)
    from cosim.sweep.report import write_report

    figures: list[str] = []
    write_report(result, plot=plot, folder=folder, figures=figures)
    earlier = outdir.read_marker(folder, sweep_folder.MARKER, "a sweep's sweep.json",
                                 sweep_folder.MAX_BYTES)
    sweep_folder.mark(folder, earlier, sweep_folder.own_files(earlier) + figures)
    return result


def _cell(value) -> object:
    if value is None:
        return ""
    if isinstance(value, dict | list):
        return json.dumps(value, default=str)
    return value


def write_summary_csv(result: SweepResult, folder) -> Path:
    """One row per run: its id, status, the axis values and every metric."""
    metrics = sorted({k for o in result.outcomes.values() for k in o["metrics"]})
    plans = {p.run_id: p for p in result.sweep.runs}
    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(["run_id", "status", "failure", "wall_time_s", *result.sweep.axes, *metrics])
    for run_id, o in result.outcomes.items():
        reason = (o.get("failure") or {}).get("reason", "") if o["status"] not in ENDED \
            else ""
        w.writerow([run_id, o["status"], reason, _cell(o.get("wall_time_s")),
                    *[_cell(plans[run_id].axes.get(a)) for a in result.sweep.axes],
                    *[_cell(o["metrics"].get(m)) for m in metrics]])
    folder.write_atomic("summary.csv", text.getvalue())
    return result.out / "summary.csv"
