"""Sweeps through a running Dask scheduler (`lidar-esc sweep --scheduler`): a `dask scheduler`
and two `dask worker` processes started by hand, as on a cluster, give the local sweep's
results, survive a killed worker, and an unreachable scheduler is one line. (A module of its
own, beside tests/test_sweep.py, so that pytest-xdist can run the two at once.)"""

import os
import subprocess
import sys
import time

import pytest

from cosim.run import run_scenario
from cosim.sweep.runner import run_sweep
from cosim.sweep.scheduler import Scheduler
from cosim.sweep.spec import load_sweep
from lidar_esc.cli import main

from .fmu_helpers import ours
from .processes import PATIENCE, json_written, reaped, wait_until
from .test_sweep import BASE, _rows, loop_sweep

# What a scheduler runs does not depend on the method: the comparison's sweep runs the robot's
# ESC-only loop as its second method, not the improved one, whose optimum map every fresh
# worker process builds for ~2.5 s of CPU at its first run (tests/test_sweep.py runs the
# improved one on reused local workers). The killed-worker test keeps the improved one: its
# slow first run keeps runs under way when the worker is killed.
METHODS = """
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only}
"""


@pytest.fixture
def dask_cluster(tmp_path):
    """A `dask scheduler` and two `dask worker` processes on loopback, started by hand as on
    a cluster: (the scheduler's address, the two worker processes). They are stopped however
    the set-up ends (``reaped``), and the address is read once the scheduler has written its
    whole file, not as soon as the file exists."""
    bin_dir = os.path.dirname(sys.executable)
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="1")
    sched_file = tmp_path / "scheduler.json"
    with reaped() as scheduler, reaped() as workers:
        # (the workers are reaped first: a worker stopped after its scheduler retries the lost
        # connection for seconds before it exits, 8 s against 0.4 s in this order)
        scheduler.append(subprocess.Popen(
            [f"{bin_dir}/dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)], env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        written = json_written(sched_file, "address")
        wait_until(written, scheduler[0], "the scheduler's whole address file")
        address = written()["address"]
        for _ in range(2):
            workers.append(subprocess.Popen([f"{bin_dir}/dask", "worker", address, "--nthreads",
                                             "1", "--no-dashboard"], env=env,
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address) as client:
            client.wait_for_workers(2, timeout=PATIENCE)
        yield address, workers


def test_the_same_sweep_runs_on_a_running_scheduler(tmp_path, dask_cluster):
    ours()
    path = loop_sweep(tmp_path, stop=10, methods=METHODS)
    local = run_sweep(path, tmp_path / "local", workers=1, progress=False)
    remote = run_sweep(path, tmp_path / "remote", progress=False,
                       scheduler=Scheduler(dask_cluster[0], trust=True))  # our own, on loopback
    assert remote.workers == 2 and remote.count("completed") == 4
    assert len({o["worker_pid"] for o in remote.outcomes.values()}) == 2
    for run_id in local.outcomes:
        a = (tmp_path / "local" / "runs" / run_id / "results.csv").read_bytes()
        b = (tmp_path / "remote" / "runs" / run_id / "results.csv").read_bytes()
        assert a == b


def test_a_sweep_through_scheduler_survives_a_worker_killed_mid_sweep(tmp_path, dask_cluster):
    """`lidar-esc sweep --scheduler`: one of the two workers is killed once the first run has
    finished (the other runs are then under way); the lost runs go to the worker left, and
    every run equals the same run alone, byte for byte."""
    import signal
    import threading

    ours()
    address, workers = dask_cluster
    path, out = loop_sweep(tmp_path, stop=30), tmp_path / "remote"
    code = []
    sweep = threading.Thread(target=lambda: code.append(main(
        ["sweep", str(path), "--out", str(out), "--scheduler", address, "--trust-scheduler",
         "--quiet"])))
    sweep.start()
    deadline = time.time() + 300
    while not list(out.glob("runs/*/summary.json")) and time.time() < deadline:
        sweep.join(timeout=0.1)  # polls for the first finished run; no fixed wait
    workers[0].send_signal(signal.SIGKILL)
    sweep.join(timeout=600)
    assert workers[0].wait(timeout=30) == -signal.SIGKILL
    assert code == [0]
    rows = _rows(out / "summary.csv")
    assert len(rows) == 4 and all(r["status"] == "completed" for r in rows)
    for plan in load_sweep(path).runs:
        sets = [f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"
                for k, v in plan.parameters.items()]
        single = tmp_path / "single" / plan.run_id
        run_scenario(BASE, single, sets=sets, stop_time=30, progress=False, plot=False)
        assert (single / "results.csv").read_bytes() == \
            (out / "runs" / plan.run_id / "results.csv").read_bytes()


def test_an_unreachable_scheduler_is_one_clear_line(tmp_path, capsys, monkeypatch):
    from cosim.sweep import scheduler

    # Dask retries a refused connection until the connection's deadline (10 s): 2 s gives
    # the same line sooner (the thread's own deadline, 1.5 x, is still 1 s after Dask's).
    monkeypatch.setattr(scheduler, "CONNECT_S", 2.0)
    ours()
    path = loop_sweep(tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                 "tcp://127.0.0.1:9", "--trust-scheduler"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot connect" in err
