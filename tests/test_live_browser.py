"""`lidar-esc live` in a real browser: Debian's headless Chromium, driven by playwright.

The page is the one a user opens, under its own Content-Security-Policy (no bypass). Every
wait is for a sign on the page (a value, a message, a status), bounded by TIMEOUT_MS, never a
time: the run starts paused and runs only while the test lets it, so nothing races the page.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from matplotlib.image import imread

from cosim.live.run import LiveInThread

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "scenarios" / "default.yaml"
CORRIDOR = REPO / "scenarios" / "experiment2" / "model-guided_corridor.yaml"
CHROMIUM = shutil.which("chromium")
TIMEOUT_MS = 120_000  # a bound for a stuck test, never a pace
# R_ref, J, I and PN, as lidar_esc.live_view colours them
TRACES = [(0x08, 0x30, 0x6B), (0xFF, 0x7F, 0x0E), (0x94, 0x67, 0xBD), (0x2C, 0xA0, 0x2C)]

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine: "
                                "`make test-tools` installs Debian's (apt-get install chromium)")


def until(page, script: str) -> None:
    """Poll ``script`` (a JS function returning a boolean) until it holds. The page's CSP
    forbids eval, which playwright's wait_for_function needs; evaluate is a DevTools call."""
    deadline = page.evaluate("() => performance.now()") + TIMEOUT_MS
    while not page.evaluate(script):
        assert page.evaluate("() => performance.now()") < deadline, f"never: {script}"
        page.wait_for_timeout(20)


def browse(tmp_path, scenario: Path, drive) -> tuple[dict, dict]:
    """``live`` in a thread, paused, and Chromium here (playwright's sync API and its greenlets
    stay in this thread) running ``drive(page)``; the run's summary and what the browser saw
    (console errors, requests elsewhere, drive's result)."""
    from playwright.sync_api import sync_playwright

    seen: dict = {"errors": [], "elsewhere": []}
    run = LiveInThread(scenario, tmp_path / "live", paused=True, pace="x10", grace_s=0.2)
    server = run.server(timeout=TIMEOUT_MS / 1000)
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
            page = b.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(TIMEOUT_MS)
            origin = f"http://127.0.0.1:{server.port}/"
            page.on("console", lambda m: m.type == "error" and seen["errors"].append(m.text))
            page.on("pageerror", lambda e: seen["errors"].append(str(e)))
            page.on("request", lambda r: r.url.startswith((origin, "data:"))
                    or seen["elsewhere"].append(r.url))
            page.goto(server.url())
            seen["result"] = drive(page)
            page.click("#stop")
            page.wait_for_selector("#message.info")  # the run's end, on the page
            b.close()
    finally:
        server.control.stop("the browser test ended")  # a no-op once the page stopped it
    return run.summary(timeout=TIMEOUT_MS / 1000), seen


def advance(page, span: float = 1.0) -> float:
    """Resume, see the plot's last time pass ``span`` seconds further, pause; the time held
    at."""
    page.click("#resume")
    # A page that has drawn no row yet has no last time (null): wait for its first one.
    until(page, "() => typeof window.liveStats.lastT === 'number'")
    t0 = page.evaluate("() => window.liveStats.lastT")
    until(page, f"() => window.liveStats.lastT > {t0} + {span}")
    page.click("#pause")
    page.wait_for_selector("#status.paused")
    until(page, "() => document.querySelector('#pause').disabled")
    # The run pauses after the step it is in; the page may still be one row behind it.
    until(page, "() => window.liveStats.heldAt !== null && window.liveStats.heldAt !== undefined"
                " && window.liveStats.lastT === window.liveStats.heldAt")
    return page.evaluate("() => window.liveStats.lastT")


def near(img: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    """Which pixels of ``img`` (0 to 255 RGB) have ``colour``, give or take antialiasing."""
    return np.all(np.abs(img - np.array(colour)) <= 12, axis=-1)


def not_blank(png: Path, colour: tuple[int, int, int], top: float = 1.0) -> tuple[float, int]:
    """The share of the image's ``top`` part that is not background, and how many pixels
    there have ``colour``."""
    img = (imread(png)[..., :3] * 255).round().astype(int)
    img = img[: int(top * len(img))]
    background = np.all(img >= 245, axis=-1)
    return 1 - background.mean(), int(near(img, colour).sum())


def trace_extent(page, panel: int, colour: tuple[int, int, int], png: Path) -> tuple[int, float]:
    """How many pixel columns of panel ``panel``'s plot area hold ``colour`` (from its first
    to its last such column), and the area's width in pixels."""
    over = page.locator("#plots .panel").nth(panel).locator(".u-over")
    over.screenshot(path=png)
    img = (imread(png)[..., :3] * 255).round().astype(int)
    columns = np.flatnonzero(near(img, colour).any(axis=0))
    return (int(columns[-1] - columns[0] + 1) if len(columns) else 0), img.shape[1]


def blocks(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in a 1-D mask, as (first, last) indices."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def tick_label_layout(page, png: Path) -> tuple[list, list]:
    """The bottom panel's value axis as drawn: (column blocks, row blocks of its tick labels)
    of the dark pixels left of the plot area, the tick marks (10 px) left out."""
    panel = page.locator("#plots .panel").last
    box, over = panel.bounding_box(), panel.locator(".u-over").bounding_box()
    panel.screenshot(path=png)
    img = (imread(png)[..., :3] * 255).round().astype(int)
    top = round(over["y"] - box["y"])
    strip = img[top: top + round(over["height"]), : round(over["x"] - box["x"]) - 11]
    dark = np.any(strip < 140, axis=-1)
    columns = blocks(dark.any(axis=0))
    labels = columns[-1]  # right-aligned to the ticks; the axis title is left of them
    return columns, blocks(dark[:, labels[0]: labels[1] + 1].any(axis=1))


def test_the_page_plots_the_run_and_its_od_control_becomes_a_replayable_event(tmp_path):
    def drive(page) -> dict:
        t_paused = advance(page, span=8.0)
        od = page.locator('#featured .control[data-ref="sensor.od"]')
        number = od.locator('input[type="number"]')
        number.fill("-1")  # outside the declared range: a message, and nothing changes
        number.press("Tab")
        page.wait_for_selector("#message:not([hidden])")
        message = page.inner_text("#message")
        slider = od.locator('input[type="range"]')
        box = slider.bounding_box()
        y = box["y"] + box["height"] / 2
        page.mouse.move(box["x"] + 2, y)  # the user drags the slider to a third of its range
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] / 3, y, steps=5)
        page.mouse.up()
        moved = float(slider.input_value())
        od.locator(".feedback", has_text="accepted").first.wait_for()  # not applied yet
        assert page.locator("#events li.user").count() == 0
        page.click("#step")  # paused: the change applies before the next step
        od.locator(".feedback.applied").first.wait_for()
        shot = tmp_path / "default.png"
        page.screenshot(path=shot)
        page.locator("#plots").screenshot(path=tmp_path / "plots.png")
        return {"t_paused": t_paused, "message": message, "moved": moved, "shot": shot,
                "events": page.locator("#events li.user").all_inner_texts(),
                "first": page.evaluate("() => window.liveStats.firstDrawn"),
                "last": page.evaluate("() => window.liveStats.lastT"),
                "extents": [trace_extent(page, i, c, tmp_path / f"trace{i}.png")
                            for i, c in enumerate(TRACES)],
                "mode_axis": tick_label_layout(page, tmp_path / "mode.png")}

    summary, seen = browse(tmp_path, DEFAULT, drive)
    r = seen["result"]
    assert seen["errors"] == [] and seen["elsewhere"] == []
    assert r["t_paused"] >= 1.0  # the plot advanced
    assert "refused" in r["message"] and "declared range" in r["message"]
    assert 0 < r["moved"] <= 4.0  # the slider moved OD off its start (0)
    assert summary["status"] == "stopped"
    applied = [a for a in summary["applied"] if a["t"] > 0]
    assert [a["set"] for a in applied] == [{"sensor.od": r["moved"]}]  # -1 changed nothing
    assert applied[0]["t"] == pytest.approx(r["t_paused"])  # before the step after the pause
    doc = yaml.safe_load((tmp_path / "live" / "session.yaml").read_text())
    assert doc["events"][-1] == applied[0]
    # Each trace is drawn over the time it has, on the run's time axis (start to stop time):
    # its colour spans that share of its panel's width, to within two pixels either end.
    scenario = yaml.safe_load(DEFAULT.read_text())
    first, span = r["first"], scenario["stop_time"] - scenario.get("start_time", 0.0)
    refs = ["esc.R_ref", "esc.J", "sensor.I", "sensor.PN"]
    for ref, (columns, width) in zip(refs, r["extents"], strict=True):
        drawn = (r["last"] - first[ref]) / span * width
        assert drawn > 15 and abs(columns - drawn) <= 4, (ref, columns, drawn)
    # Start values are not drawn: R from the first step, J from the ESC's first cost.
    rows = np.genfromtxt(tmp_path / "live" / "results.csv", delimiter=",", names=True)
    J = rows["escJ"]
    assert r["first"]["sensor.R"] == rows["time"][1]
    assert r["first"]["esc.J"] == rows["time"][np.flatnonzero(J != J[0])[0]] > rows["time"][1]
    # The mode axis: its three tick labels one above the other, each clear of the next by at
    # least half a label's height, and all clear of the axis title.
    columns, labels = r["mode_axis"]
    assert len(columns) >= 2 and columns[-1][0] - columns[-2][1] > 3, columns
    assert len(labels) == 3, labels
    tallest = max(b - a + 1 for a, b in labels)
    assert all(b[0] - a[1] - 1 >= tallest / 2 for a, b in zip(labels, labels[1:],
                                                              strict=False)), labels


def test_the_corridor_shows_its_layout_in_the_top_view(tmp_path):
    def drive(page) -> dict:
        advance(page)
        page.wait_for_selector("#scene-box:not([hidden])")
        page.locator("#scene").screenshot(path=tmp_path / "scene.png")
        page.screenshot(path=tmp_path / "corridor.png")
        return {"legend": page.locator("#legend span").all_inner_texts(),
                "target": page.locator('#featured .control[data-ref="sensor.target"] select')
                .is_disabled()}

    summary, seen = browse(tmp_path, CORRIDOR, drive)
    assert seen["errors"] == [] and seen["elsewhere"] == []
    assert summary["status"] == "stopped"
    legend = seen["result"]["legend"]
    assert {"white_wall", "matte_metal", "smooth_metal", "wood_wall_mix"} <= set(legend)
    assert seen["result"]["target"]  # the layout sets the targets: no single-target control
    share, pixels = not_blank(tmp_path / "scene.png", (0x2E, 0x8B, 0x57))
    assert pixels > 50  # beams that return, drawn
