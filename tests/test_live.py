"""`lidar-esc live` without a browser: a websocket client steers a real run of the five FMUs.

Every wait is for a sign (a message, a row, a file), never for a time."""

import asyncio
import json
import os
import select
import signal
import subprocess
import sys
import threading
from pathlib import Path

import aiohttp
import pytest
import yaml

from cosim.live.run import live
from cosim.run import run_scenario
from lidar_esc.cli import main

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "scenarios" / "default.yaml"
TIMEOUT = 120  # s: a bound for a stuck test, never a pace


class Page:
    """A websocket client that keeps what the server said."""

    def __init__(self, ws) -> None:
        self.ws, self.rows, self.notes, self.replies, self.state = ws, [], [], [], {}

    @classmethod
    async def open(cls, session, url: str, origin: str | None = None):
        base, token = url.split("/?token=")
        ws = await session.ws_connect(f"{base.replace('http', 'ws')}/ws?token={token}",
                                      origin=origin or base, max_msg_size=0)
        page = cls(ws)
        page.hello = await page.next()
        assert page.hello["type"] == "hello"
        return page

    async def next(self) -> dict:
        msg = json.loads((await asyncio.wait_for(self.ws.receive(), TIMEOUT)).data)
        self.rows += msg.get("rows", [])
        self.notes += msg.get("notes", [])
        self.state = msg.get("state", self.state)
        if msg["type"] not in ("hello", "update"):
            self.replies.append(msg)
        return msg

    async def until(self, sign) -> None:
        while not sign(self):
            await self.next()

    def t(self) -> float:
        return self.rows[-1][0] if self.rows else -1.0

    def note(self, kind: str, cid: int) -> dict | None:
        return next((n for n in self.notes if n["kind"] == kind and n.get("id") == cid), None)

    async def send(self, **msg) -> None:
        await self.ws.send_str(json.dumps(msg))

    async def set(self, ref: str, value) -> dict:
        """Send a change; the server's reply (queued, with its id, or rejected)."""
        before = len(self.replies)
        await self.send(cmd="set", values={ref: value})
        await self.until(lambda p: len(p.replies) > before)
        return self.replies[before]


def run_live(tmp_path, drive, scenario=DEFAULT, **kwargs) -> dict:
    """``live`` in this thread; ``drive(page)`` in another once the page can be opened."""
    failures = []

    def client(url: str) -> None:
        async def go():
            async with aiohttp.ClientSession() as session:
                page = await Page.open(session, url)
                await drive(page)
                await page.ws.close()
        try:
            asyncio.run(go())
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            failures.append(exc)

    def on_ready(server) -> None:
        threading.Thread(target=client, args=(server.url(),), daemon=True).start()

    summary = live(scenario, tmp_path / "live", on_ready=on_ready, say=lambda url: None,
                   grace_s=0.05, **kwargs)
    if failures:
        raise failures[0]
    return summary


def test_a_steered_paused_and_stepped_session_replays_byte_identically(tmp_path):
    """Pauses, single steps and paces change when steps run, not what they compute: the
    session's scenario, run by `lidar-esc run`, gives the same results.csv byte for byte."""
    seen = {}

    async def drive(page: Page) -> None:
        await page.until(lambda p: p.t() >= 1.0)
        await page.send(cmd="pause")
        await page.until(lambda p: p.state.get("held_at") is not None
                         and p.t() == p.state["held_at"])  # the run waits after this row
        paused_at = len(page.rows)
        for _ in range(3):
            await page.send(cmd="step")
        await page.until(lambda p: len(p.rows) >= paused_at + 3
                         and p.state.get("held_at") == p.t())
        assert len(page.rows) == paused_at + 3  # three single steps, then held again
        reply = await page.set("sensor.od", 1.3)
        assert reply["type"] == "queued"
        await page.until(lambda p: p.note("accepted", reply["id"]))
        assert len(page.rows) == paused_at + 3  # paused: a change waits for the next step
        await page.send(cmd="step")
        await page.until(lambda p: p.note("applied", reply["id"]))
        seen["applied"] = page.note("applied", reply["id"])["t"]
        bad = await page.set("sensor.od", -1)  # outside the declared range: refused at once
        assert bad["type"] == "rejected" and "declared range" in bad["reason"]
        probe = await page.set("esc.method", "no-such-method")  # refused by the component
        await page.until(lambda p: p.note("rejected", probe["id"]))
        assert "unknown ESC preset" in page.note("rejected", probe["id"])["reason"]
        await page.send(cmd="pace", pace="max")
        await page.send(cmd="resume")
        await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))
        seen["rows"] = len(page.rows)

    summary = run_live(tmp_path, drive, stop_time=6.0, pace="x10")
    assert summary["status"] == "completed"
    assert [a["set"] for a in summary["applied"]] == [{"sensor.od": 1.3}]
    out = tmp_path / "live"
    doc = yaml.safe_load((out / "session.yaml").read_text())
    assert doc["events"][3:] == [{"t": seen["applied"], "set": {"sensor.od": 1.3}}]  # after
    assert len(doc["events"]) == 4  # the scenario's own three
    assert seen["rows"] == 61  # the page saw every row
    replay = run_scenario(out / "session.yaml", tmp_path / "replay", progress=False, plot=False)
    assert replay["status"] == "completed"
    assert (out / "results.csv").read_bytes() == (tmp_path / "replay" / "results.csv").read_bytes()
    plain = run_scenario(DEFAULT, tmp_path / "plain", stop_time=6.0, progress=False, plot=False)
    assert plain["status"] == "completed"  # and the change did change the run
    assert (out / "results.csv").read_bytes() != (tmp_path / "plain" / "results.csv").read_bytes()


def test_closing_the_page_stops_the_run_and_its_session_replays(tmp_path):
    async def drive(page: Page) -> None:
        await page.until(lambda p: p.t() >= 0.5)
        reply = await page.set("sensor.visibility_m", 4.0)
        await page.until(lambda p: p.note("applied", reply["id"]))
        await page.until(lambda p: p.t() >= page.note("applied", reply["id"])["t"] + 0.5)
        # the page closes here (run_live closes the websocket)

    summary = run_live(tmp_path, drive, pace="x10")
    assert summary["status"] == "stopped"
    assert summary["failure"]["reason"] == "the page was closed"
    out = tmp_path / "live"
    stopped = summary["failure"]["time_s"]
    assert json.loads((out / "summary.json").read_text())["status"] == "stopped"
    doc = yaml.safe_load((out / "session.yaml").read_text())
    assert doc["stop_time"] == stopped < 240
    run_scenario(out / "session.yaml", tmp_path / "replay", progress=False, plot=False)
    assert (out / "results.csv").read_bytes() == (tmp_path / "replay" / "results.csv").read_bytes()


async def _status(session, url: str, **headers) -> int:
    async with session.get(url, headers=headers) as resp:
        return resp.status


def test_the_server_refuses_requests_without_the_token_or_from_elsewhere(tmp_path):
    checks = {}

    def client(server) -> None:
        async def go():
            base, good = f"http://127.0.0.1:{server.port}", server.url()
            ws_url = f"ws://127.0.0.1:{server.port}/ws?token={server.token}"
            async with aiohttp.ClientSession() as s:
                checks["page"] = await _status(s, good)
                checks["uplot"] = await _status(
                    s, f"{base}/static/uPlot.iife.min.js?token={server.token}")
                async with s.get(good) as resp:
                    checks["csp"] = resp.headers.get("Content-Security-Policy", "")
                checks["no token"] = await _status(s, f"{base}/")
                checks["wrong token"] = await _status(s, f"{base}/?token=x{server.token[1:]}")
                checks["static without token"] = await _status(s, f"{base}/static/live.js")
                checks["rebinding host"] = await _status(s, good, Host=f"evil.example:"
                                                                        f"{server.port}")
                checks["other origin"] = await _status(s, good, Origin="http://evil.example")
                checks["cross-site fetch"] = await _status(s, good, **{"Sec-Fetch-Site":
                                                                       "cross-site"})
                for name, origin in (("ws other origin", "http://evil.example"),
                                     ("ws no origin", None)):
                    try:
                        async with s.ws_connect(ws_url, origin=origin):  # None: no Origin
                            checks[name] = 101
                    except aiohttp.WSServerHandshakeError as exc:
                        checks[name] = exc.status
                page = await Page.open(s, good)
                checks["junk"] = (await page.set("no_such.thing", 1))["type"]
                await page.send(cmd="stop")
                await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))
        asyncio.run(go())

    summary = live(DEFAULT, tmp_path / "live", paused=True, say=lambda url: None,
                   on_ready=lambda server: threading.Thread(target=client, args=(server,),
                                                            daemon=True).start(),
                   grace_s=0.05)
    assert summary["status"] == "stopped"
    assert checks.pop("page") == checks.pop("uplot") == 200
    assert "default-src 'self'" in checks.pop("csp")
    assert checks.pop("junk") == "rejected"
    assert checks == dict.fromkeys(checks, 403) and len(checks) == 8


def test_ctrl_c_leaves_a_complete_stopped_folder_and_exits_cleanly(tmp_path):
    out = tmp_path / "live"
    proc = subprocess.Popen([Path(sys.executable).with_name("lidar-esc"), "live", str(DEFAULT),
                             "--out", str(out), "--pace", "x10"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        ready, _, _ = select.select([proc.stdout], [], [], TIMEOUT)
        assert ready, "no URL printed"
        url = proc.stdout.readline().split()[-1]

        async def go():
            async with aiohttp.ClientSession() as s:
                page = await Page.open(s, url)
                await page.until(lambda p: p.t() >= 1.0)
                proc.send_signal(signal.SIGINT)
                await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))
        asyncio.run(go())
        stdout, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr  # no abort at exit either (pythonfmu's guard)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "stopped"
    assert summary["failure"]["reason"] == "interrupted (Ctrl-C or SIGTERM)"
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == summary["steps_done"] + 2 and rows[-1].count(",") == rows[0].count(",")
    assert (out / "session.yaml").is_file() and "session:" in stdout


@pytest.mark.parametrize("argv, needle", [
    (["live", "no_such.yaml"], "no_such.yaml"),
    (["live", str(DEFAULT), "--port", "70000"], "70000"),
    (["live", str(DEFAULT), "--pace", "x3"], "x3"),
    (["live", str(DEFAULT), "--view", "nope"], "no such live view"),
    (["live", str(DEFAULT), "--set", "sensor.od=-2"], "declared range"),
])
def test_bad_input_is_one_line_and_exit_2_before_anything_listens(tmp_path, capsys, argv,
                                                                   needle):
    code = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_pages_keep_a_bounded_window_whose_cursors_stay_valid():
    from cosim.live.control import Recent

    kept = Recent(3)
    for i in range(5):
        kept.append(i)
    assert len(kept) == 5 and kept.last() == 4
    assert kept.since(0) == [2, 3, 4]  # the oldest are gone, the positions are not
    assert kept.since(3) == [3, 4] and kept.since(3, 4) == [3] and kept.since(5) == []


def test_a_page_gets_json_it_can_parse_when_an_output_is_not_finite():
    from cosim.run import strict_json

    assert json.loads(strict_json({"rows": [[0.0, float("nan"), float("inf")]]}, None)) == {
        "rows": [[0.0, None, None]]}


def test_without_a_view_the_page_plots_the_outputs_by_unit_and_offers_every_tunable(tmp_path):
    """The generic page, as for any system or SSP: nothing of the application's plug-in."""
    seen = {}

    async def drive(page: Page) -> None:
        seen.update(page.hello)
        await page.send(cmd="stop")
        await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))

    summary = run_live(tmp_path, drive, paused=True, view="none")
    assert summary["status"] == "stopped"
    units = {o["unit"] or "no unit" for o in seen["outputs"] if o["type"] == "Real"}
    assert {p["title"] for p in seen["panels"]} - {"discrete"} == units
    assert not seen["has_scene"] and seen["featured"] == []
    refs = {c["ref"] for c in seen["controls"]}
    assert {"sensor.od", "esc.method", "pid.controller"} <= refs  # tunable parameters
    assert "pid.R" not in refs and all(c["causality"] in ("parameter", "input")  # pid.R: wired
                                      for c in seen["controls"])


def test_the_vendored_plotting_library_is_the_published_file_its_readme_names():
    import hashlib
    import re

    vendor = REPO / "cosim" / "live" / "static" / "vendor"
    listed = dict(re.findall(r"\| `([^`]+)` \| `([0-9a-f]{64})` \|",
                             (vendor / "README.md").read_text()))
    assert set(listed) == {"uPlot.iife.min.js", "uPlot.min.css"}
    for name, digest in listed.items():
        assert hashlib.sha256((vendor / name).read_bytes()).hexdigest() == digest
