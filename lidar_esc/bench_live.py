"""``make bench``'s figures of ``lidar-esc live`` (issue 27, item 8), measured side by side:

* live_max_over_run: the speed of a live run "as fast as it can", with a page connected and
  reading every update, over ``lidar-esc run``'s speed on the same scenario (both write their
  run folder; no plot), best of a few alternating repeats;
* live_x10_page_updates_per_s: at x10, how many times a second the page in headless Chromium
  redraws its plots (the page's own count), over about two wall seconds of the run, once the
  plots hold 200 s of it (2,000 points a trace: redraws cost more as the plots fill).
"""

from __future__ import annotations

import asyncio
import json
import shutil
import tempfile
import threading
import time
from pathlib import Path

import aiohttp

from cosim.live.run import LiveInThread, live
from cosim.run import run_scenario

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "scenarios" / "default.yaml"
FILLED_S = 200.0  # simulated seconds on the plots before the page's redraws are counted


def _reader(server) -> None:
    """A page's websocket in another thread: read every update until the run's end."""

    async def go() -> None:
        base = f"ws://127.0.0.1:{server.port}/ws?token={server.token}"
        async with aiohttp.ClientSession() as session, session.ws_connect(
                base, origin=f"http://127.0.0.1:{server.port}", max_msg_size=0) as ws:
            async for msg in ws:
                notes = json.loads(msg.data).get("notes", [])
                if any(n["kind"] == "ended" for n in notes):
                    return

    threading.Thread(target=lambda: asyncio.run(go()), daemon=True).start()


def live_over_run(repeats: int = 3, scenario: Path = DEFAULT) -> tuple[float, float]:
    """(live wall s, run wall s), each the best of ``repeats``, taken in turn."""
    best_live = best_run = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            start = time.perf_counter()
            run_scenario(scenario, Path(tmp, f"run{i}"), progress=False, plot=False)
            best_run = min(best_run, time.perf_counter() - start)
            start = time.perf_counter()
            summary = live(scenario, Path(tmp, f"live{i}"), pace="max", say=lambda url: None,
                           on_ready=_reader, grace_s=0.0, plot=False)
            best_live = min(best_live, time.perf_counter() - start)
            if summary["status"] != "completed":
                raise RuntimeError(f"the live run {summary['status']}: {summary['failure']}")
    return best_live, best_run


def page_updates_at_x10(scenario: Path = DEFAULT) -> float | None:
    """Plot redraws per wall second of the page in headless Chromium at x10; None without
    a browser."""
    chromium = shutil.which("chromium")
    if chromium is None:
        return None
    from playwright.sync_api import sync_playwright

    read = "() => [performance.now(), window.liveStats.redraws, window.liveStats.lastT]"
    with tempfile.TemporaryDirectory() as tmp:
        run = LiveInThread(scenario, Path(tmp, "live"), paused=True, pace="x10", grace_s=0.2,
                           plot=False, stop_time=3 * FILLED_S)
        server = run.server(timeout=120)
        try:  # playwright's sync API in this thread: its greenlets must not change threads
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
                page = b.new_page()
                page.goto(server.url())
                page.select_option("#pace", "max")  # fill the plots first: 2,000 rows each
                page.click("#resume")
                while (page.evaluate(read)[2] or 0.0) < FILLED_S:
                    page.wait_for_timeout(20)
                page.click("#pause")
                page.wait_for_selector("#status.paused")
                page.select_option("#pace", "x10")
                page.click("#resume")
                t0, n0, sim0 = page.evaluate(read)
                while page.evaluate(read)[2] < sim0 + 20.0:  # two wall seconds at x10
                    page.wait_for_timeout(20)
                t1, n1, _ = page.evaluate(read)
                page.click("#stop")
                page.wait_for_selector("#message.info")
                b.close()
        finally:
            server.control.stop("the benchmark ended")
            run.summary(timeout=120)
    return (n1 - n0) / ((t1 - t0) / 1000.0)


def bench_live(repeats: int = 3) -> dict[str, tuple[float, str]]:
    live_s, run_s = live_over_run(repeats)
    out = {"live_max_over_run": (run_s / live_s, "ratio"),
           "live_max_240s_wall": (live_s, "s"), "run_240s_wall": (run_s, "s")}
    rate = page_updates_at_x10()
    if rate is not None:
        out["live_x10_page_updates_per_s"] = (rate, "per_s")
    return out
