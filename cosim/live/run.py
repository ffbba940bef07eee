"""``live``: run a scenario into its folder while a local page watches and steers it.

The run is ``cosim.run``'s (its folder, lock, results.csv, summary.json, plot and the same
checks), in a thread of its own, with two more parts: ``LiveFeed`` and ``PageChanges``
(``cosim.live.control``). The server runs in the calling thread. The run waits for the first
page; closing every page (and not reopening one within ``GRACE_S``), the page's stop button
and Ctrl-C end it with status ``stopped``. ``session.yaml`` (``cosim.live.session``) is
rewritten after every change, so the folder replays the session however it ended.
"""

from __future__ import annotations

import asyncio
import queue
import signal
import threading
import warnings
from pathlib import Path

from cosim import outdir
from cosim.instances import FreshInstances
from cosim.live import session
from cosim.live.control import LiveControl, LiveFeed, PageChanges, Probe
from cosim.live.server import GRACE_S, LiveServer, beyond_this_machine, check_host
from cosim.live.views import view as find_view
from cosim.run import invocation, prepared, run_loaded
from cosim.scenario import algorithm_of


class LiveHostWarning(UserWarning):
    """The page listens on an address other machines can reach."""


class _Run(threading.Thread):
    """The run in its own thread; its summary or its exception, for the caller."""

    def __init__(self, target) -> None:
        super().__init__(name="live-run", daemon=True)
        self._target_fn, self.summary, self.error = target, None, None

    def run(self) -> None:
        try:
            self.summary = self._target_fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            self.error = exc


def live(scenario_path: str | Path, out: str | Path, *, algorithm: str | None = None,
         overwrite: bool = False, host: str = "127.0.0.1", port: int = 0, pace: str = "x1",
         paused: bool = False, view: str | None = None, say=print, on_ready=None,
         grace_s: float = GRACE_S, plot: bool = True, **options) -> dict:
    """Serve the page, run the scenario as it asks, and return the run's summary.

    ``options`` are the scenario's of ``cosim.options`` (``cosim.run.prepared``'s).
    ``say(url)`` gets each URL the
    page answers at (one per address of this machine for 0.0.0.0 or ::), after a warning
    (``LiveHostWarning``, one line) if other machines can reach it;
    ``on_ready(server)``, if given, is called once the page can be opened (tests and
    benchmarks connect there); ``grace_s``: how long a run waits for a page to come back after
    the last one closed; ``plot``: the run's plot.png, as ``run_scenario``. Bad input is
    refused before anything listens or is written, as ``run_scenario`` refuses it."""
    out = Path(out)
    host = check_host(host)
    outdir.check_fresh(out, overwrite)
    scenario = prepared(scenario_path, **options)
    plugin = find_view(view, scenario)
    algorithm = algorithm_of(scenario, algorithm)
    how = invocation(scenario_path, algorithm=algorithm, plot=plot, **options)
    earlier = (scenario.doc.get("session") or {}).get("swaps", {})  # a session run live again
    replay = {"algorithm": algorithm, "swaps": {**earlier, **how["swaps"]},
              "digests": session.digests(scenario)}
    pool = FreshInstances()
    control = LiveControl(scenario, pace, paused, Probe(scenario, pool))

    def record() -> None:
        stopped = control.rows.last()[0] if control.stop_reason is not None and control.rows \
            else None
        session.write(out, scenario, control.events, replay, stopped)

    def run() -> dict:
        try:
            summary = run_loaded(scenario, out, how, instances=pool, overwrite=overwrite,
                                 observers=[LiveFeed(control, on_start=record)],
                                 manipulators=[PageChanges(control, on_applied=record)])
        except BaseException:
            control.finish("not run")
            raise
        control.note("ended", status=summary["status"], failure=summary["failure"],
                     out=str(out))
        control.finish(summary["status"])
        return summary

    try:
        server = LiveServer(control, scenario, plugin, host, port, grace_s=grace_s)
        return asyncio.run(_serve(control, server, _Run(run), say, on_ready))
    finally:
        pool.close()


async def _serve(control: LiveControl, server: LiveServer, thread: _Run, say,
                 on_ready) -> dict:
    """Listen, start the run, offer the URL once it initialized, and end when the run has
    ended and the server is told to close (the pages closed, or Ctrl-C)."""
    loop = asyncio.get_running_loop()
    news = asyncio.Event()  # the run became ready, or ended
    control.listeners.append(lambda: loop.call_soon_threadsafe(news.set))
    await server.start()
    interrupts = 0

    def interrupt() -> None:
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:  # a second one: do not wait for the run's current step
            raise KeyboardInterrupt
        control.stop("interrupted (Ctrl-C or SIGTERM)")
        server.closed.set()

    handlers = []
    try:
        thread.start()
        while not (control.ready.is_set() or control.ended.is_set()):
            await news.wait()
            news.clear()
        if not control.ready.is_set():
            await loop.run_in_executor(None, thread.join)
            raise thread.error or RuntimeError("the run ended before it started")
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.add_signal_handler(sig, interrupt)
                handlers.append(sig)
        if beyond_this_machine(server.host):
            warnings.warn(f"--host {server.host}: the page listens beyond this machine ("
                          + (f"every {server.family()} interface" if server.unspecified()
                             else server.host)
                          + "): anyone who can reach it and learns the URL's token can watch "
                          "and steer the run", LiveHostWarning, stacklevel=1)
        for url in server.urls():
            say(url)
        if on_ready:
            on_ready(server)
        await server.closed.wait()
        while not control.ended.is_set():
            await news.wait()
            news.clear()
        await loop.run_in_executor(None, thread.join)
        if thread.error is not None:
            raise thread.error
        return thread.summary
    finally:
        for sig in handlers:
            loop.remove_signal_handler(sig)
        await server.close()


class LiveInThread:
    """``live`` in a thread of its own, for a caller that drives the page from its thread (a
    browser test, a benchmark, a notebook): ``server()`` once the page can be opened,
    ``summary()`` when the run has ended. ``kwargs`` are ``live``'s."""

    def __init__(self, scenario_path: str | Path, out: str | Path, **kwargs) -> None:
        self._ready: queue.Queue = queue.Queue()
        self._result: dict = {}

        def run() -> None:
            try:
                self._result["summary"] = live(scenario_path, out, say=lambda url: None,
                                               on_ready=self._ready.put, **kwargs)
            except BaseException as exc:  # noqa: BLE001 - raised in the caller's thread
                self._result["error"] = exc
            finally:
                self._ready.put(None)

        self._thread = threading.Thread(target=run, name="live", daemon=True)
        self._thread.start()

    def server(self, timeout: float | None = None) -> LiveServer:
        server = self._ready.get(timeout=timeout)
        if server is None:
            raise self._result.get("error") or RuntimeError("the live run ended before it "
                                                            "served a page")
        return server

    def summary(self, timeout: float | None = None) -> dict:
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise TimeoutError(f"the live run did not end within {timeout} s")
        if "error" in self._result:
            raise self._result["error"]
        return self._result["summary"]
