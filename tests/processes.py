"""The tests' child processes: waiting for a sign of a phase, never for a fixed time.

``stop_at`` makes a child Python stop itself at an exact point (tests/stop_at), so that a
signal or a second process meets it in that phase however fast or slow the machine is.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

STOP_AT = Path(__file__).resolve().parent / "stop_at"
# Only against hangs: a loaded machine (two busy processes per core) may take minutes.
PATIENCE = 600.0


def stop_at(spec: str, env: dict | None = None) -> dict:
    """The environment of a child Python that stops (SIGSTOP) at audit event ``spec``:
    ``event:needle[:n]``, the n-th event whose first argument contains ``needle``."""
    env = dict(os.environ if env is None else env)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(STOP_AT), env.get("PYTHONPATH")]))
    env["LIDAR_ESC_STOP_AT"] = spec
    return env


def default_sigint() -> None:
    """preexec_fn: SIGINT at its default, as from a terminal, also when the tests run in a
    background job (which ignores SIGINT, and Python then installs no handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_stopped(proc: subprocess.Popen) -> None:
    """Block until ``proc`` has stopped itself (``stop_at``); fail if it ended instead."""
    _, status = os.waitpid(proc.pid, os.WUNTRACED)
    if not os.WIFSTOPPED(status):
        proc.returncode = os.waitstatus_to_exitcode(status)
        raise AssertionError(f"the process ended ({proc.returncode}) before its stop point")


def wait_until(sign: Callable[[], bool], proc: subprocess.Popen, what: str) -> None:
    """Poll ``sign`` until it holds; fail if ``proc`` ends first (or after PATIENCE)."""
    deadline = time.monotonic() + PATIENCE
    while not sign():
        assert proc.poll() is None, f"the process ended ({proc.returncode}) before {what}"
        assert time.monotonic() < deadline, f"no sign of {what} after {PATIENCE:g} s"
        time.sleep(0.02)


def rows_written(path: Path) -> int:
    """The whole data rows of a results file written so far (0 if there is none yet)."""
    try:
        return max(path.read_bytes().count(b"\n") - 1, 0)
    except FileNotFoundError:
        return 0


def json_written(path: Path, key: str) -> Callable[[], dict | None]:
    """A sign for ``wait_until``: the JSON object another process writes at ``path`` is
    whole (it parses and holds ``key``), not merely there: a file exists from its first byte,
    and a reader that came too early gets an empty or half-written text."""
    def sign() -> dict | None:
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return doc if isinstance(doc, dict) and key in doc else None
    return sign


@contextlib.contextmanager
def reaped(procs: list[subprocess.Popen] | None = None):
    """A list for the child processes a test or a fixture starts: however the block ends (a
    failed wait, a failed assertion, Ctrl-C), every child still running is terminated, and
    killed if it does not end within PATIENCE, and waited for: none is left over."""
    procs = [] if procs is None else procs
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    _signal(p, signal.SIGTERM)
                    _signal(p, signal.SIGCONT)  # one that stopped itself (stop_at) too
        for p in procs:
            try:
                p.wait(timeout=PATIENCE)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _signal(proc: subprocess.Popen, sig: int) -> None:
    """To the process, or to its whole group if it leads one (start_new_session)."""
    if os.getpgid(proc.pid) == proc.pid:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
