# ruff: noqa: F811
"""The fourth audit's hostile inputs (issue 35): looking runs no code, --overwrite deletes only
what a run created, the live page exposes and accepts nothing it should not, session files
replay exactly, input files have one source per variable, in-process components cannot end a
run silently or hold it past a signal, and every bound holds.

``CASES`` is the table of command lines (tests/hostile_table.py runs it against any tree, one
process per case, for the issue's before/after table): each exits with its code, says what the
needles say on one line, changes nothing outside ``o/`` (the temporary folders included) and
runs no code of the user's files (``PROBE_MARKER``). The rest are the cases that need a live
page, a signal, a memory count or a library call; each names the audit's case it makes."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import pytest
import yaml

from lidar_esc.cli import main

from .fmu_helpers import REPO, ours

# The fixtures of the second audit's table (its C FMUs, a finished run, the workspace) serve
# this one too: imported, they are named again as the tests' arguments (F811).
from .test_hostile2 import (  # noqa: F401 - hostile_table.py reads _HOLDERS, _zip_edit here
    _HOLDERS,
    Workspace,
    _snapshot,
    _zip_edit,
    finished,
    fmus,
    workspace,
)

LOOP = REPO / "scenarios" / "default.yaml"

# In-process components of the cases: each module writes $PROBE_MARKER when imported, so a
# command that imports it is seen to run its code.
COMPONENTS = '''
import os
import sys
import time

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String

open(os.environ.get("PROBE_MARKER", os.devnull), "w").close()


class Box(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y, self.gain, self.flag, self.label = 0.0, 1.0, False, ""
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(String("label", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.tunable))

    def do_step(self, t, h):
        self.y = self.gain * (t + h)
        return True


class Exits(Box):
    def do_step(self, t, h):
        if t >= 0.25:
            sys.exit(0)
        return True


class Short(Box):  # (y is the value reference 0; the description reads the others)
    def get_real(self, vrs):
        return [] if 0 in vrs else super().get_real(vrs)


class Strings(Box):
    def get_real(self, vrs):
        return ["abc" for _ in vrs] if 0 in vrs else super().get_real(vrs)


class Refuses(Box):
    def __init__(self, **kwargs):
        raise ValueError("no licence for this box")


class Hangs(Box):
    def do_step(self, t, h):
        if t >= 0.25:
            for sig in os.environ["HANG_SIGNALS"].split(","):
                os.kill(os.getpid(), int(sig))
            time.sleep(600)
        return True
'''


def _box(ws: Workspace, cls: str = "Box", where: str = "", name: str = "sys.yaml") -> Path:
    """A system of one in-process component b of class ``cls`` from comp.py."""
    ws.file("comp.py", COMPONENTS)
    return ws.file(name, f"components:\n  b: {{python: '{where}comp.py:{cls}'}}\n")


def _box_run(ws: Workspace, cls: str, *extra: str) -> list[str]:
    return ["run", str(ws.scenario(system=_box(ws, cls))), "--out", str(ws.root / "o"), *extra]


def _elsewhere(ws: Workspace) -> Path:
    """A scenario here whose system lives in another folder and names a file elsewhere."""
    ws.file("comp.py", COMPONENTS)
    system = ws.file("elsewhere/sys.yaml", "components:\n  b: {python: '../comp.py:Box'}\n")
    return ws.scenario(system=system)


def _finished_with_users_files(ws: Workspace) -> list[str]:
    """A run of this tree in o/, then the user's own files of a run's names put beside it."""
    sc = ws.scenario()
    assert main(["run", str(sc), "--out", str(ws.root / "o")]) == 0
    ws.user_files("o", "session.yaml", "vars.png", "checkpoint.json")
    return ["run", str(sc), "--out", str(ws.root / "o"), "--overwrite"]


def _input_run(ws: Workspace, csv: str | bytes, *extra: str, scenario: str = "",
               system: Path | None = None) -> list[str]:
    return ["run", str(ws.scenario(scenario, system=system)), "--input-file",
            str(ws.file("in.csv", csv)), "--out", str(ws.root / "o"), *extra]


def _fifo(ws: Workspace) -> list[str]:
    os.mkfifo(ws.root / "in.csv")
    return ["run", str(ws.scenario()), "--input-file", str(ws.root / "in.csv"), "--out",
            str(ws.root / "o")]


def _device_ssp(ws: Workspace) -> list[str]:
    os.symlink("/dev/zero", ws.root / "zero.ssp")
    return ["run", str(ws.root / "zero.ssp"), "--out", str(ws.root / "o")]


def _results_folder(ws: Workspace, column: str, summary: dict | None = None) -> Path:
    folder = ws.root / "o"
    ws.file("o/results.csv", f"time,{column}\n0,1\n1,2\n")
    if summary is not None:
        ws.file("o/summary.json", json.dumps(summary))
    return folder


def _session(ws: Workspace, *extra: str) -> Path:
    """The session.yaml of a live run of this tree on ws's system (no page: it stops at
    once), in s/."""
    from cosim.live.run import live

    def stop(server) -> None:
        server.control.stop("the test stops it")
        server.closed.set()

    sc = ws.scenario("record: [p.y]\n")
    live(sc, ws.root / "s", say=lambda url: None, on_ready=stop, grace_s=0.01, paused=True)
    return ws.root / "s" / "session.yaml"


def _edited_after_session(ws: Workspace) -> list[str]:
    session = _session(ws)
    ws.file("sys.yaml", ws.root.joinpath("sys.yaml").read_text() + "seeds: []\n")
    return ["run", str(session), "--out", str(ws.root / "o")]


# (id, build(ws) -> argv, exit code, substrings its stderr, or stdout for exit 0, must hold)
CASES = [
    # --- code from a file the user only looks at -------------------------------------------
    ("info-python-a-program-entry", lambda ws: ["info", str(ws.file(
        "sys.yaml", "components:\n  b: {python: 'pygments.__main__:Box'}\n"))], 2,
     ["sys.yaml", "components.b.python", "program entry"]),
    ("info-system-imports-no-module", lambda ws: ["info", str(_box(ws))], 0,
     ["not imported", "--import", "comp.py (python:)"]),
    ("check-system-imports-no-module", lambda ws: ["check-system", str(_box(ws))], 3,
     ["not checked", "b (python:comp.py:Box)", "--import"]),
    ("check-imports-no-module", lambda ws: ["check", str(ws.scenario(system=_box(ws)))], 3,
     ["nothing was initialized", "--import"]),
    ("export-refuses-before-importing", lambda ws: ["export", "--scenario", str(ws.scenario(
        system=_box(ws))), "--out", str(ws.root / "e")], 2,
     ["components.b runs in-process", "an export holds FMUs"]),
    ("info-scenario-naming-a-system-elsewhere", lambda ws: ["info", str(_elsewhere(ws))], 0,
     ["elsewhere/sys.yaml", "code that runs when this runs", "comp.py (python:)"]),
    ("session-whose-system-changed-since", _edited_after_session, 2,
     ["session.yaml", "session.digests", "sys.yaml changed since the session"]),
    # --- data loss ---------------------------------------------------------------------------
    ("run-overwrite-keeps-the-users-files", _finished_with_users_files, 2,
     ["--out", "checkpoint.json, session.yaml, vars.png", "no run.json lists them"]),
    # --- exposure ----------------------------------------------------------------------------
    ("live-host-empty", lambda ws: ["live", str(ws.scenario()), "--host", "",
                                    "--out", str(ws.root / "o")], 2, ["--host", "empty"]),
    ("live-host-a-dns-name", lambda ws: ["live", str(ws.scenario()), "--host", "evil.example",
                                         "--out", str(ws.root / "o")], 2,
     ["--host", "not an IP address"]),
    # --- wrong answers, silently -------------------------------------------------------------
    ("input-file-and-set-on-one-variable", lambda ws: _input_run(
        ws, "time,p.u\n0,1\n1,2\n", "--set", "p.u=3"), 2,
     ["--set p.u=3", "in.csv", "one source per variable"]),
    ("input-file-and-event-on-one-variable", lambda ws: _input_run(
        ws, "time,p.u\n0,1\n1,2\n", scenario="events: [{t: 0.5, set: {p.u: 7}}]\n"), 2,
     ["s.yaml", "the event at t=0.5 s", "in.csv", "one source per variable"]),
    ("input-file-a-column-twice", lambda ws: _input_run(ws, "time,p.u,p.u\n0,1,5\n1,2,6\n"), 2,
     ["in.csv", "'p.u' appears twice"]),
    ("python-do-step-calls-sys-exit", lambda ws: _box_run(ws, "Exits"), 1,
     ["b at t=0.3 s: do_step raised SystemExit(0) at", "comp.py line"]),
    ("set-dither-phase-1e308", lambda ws: ["run", str(LOOP), "--set", "esc.dither_phase=1e308",
                                           "--out", str(ws.root / "o")], 2,
     ["--set esc.dither_phase=1e308", "declared range"]),
    ("set-a-real-to-1_000", lambda ws: ["run", str(ws.scenario()), "--set", "p.a=1_000",
                                        "--out", str(ws.root / "o")], 2,
     ["--set p.a=1_000", "not a valid Real"]),
    # --- unbounded or stuck ------------------------------------------------------------------
    ("input-file-dev-zero", lambda ws: ["run", str(ws.scenario()), "--input-file", "/dev/zero",
                                        "--out", str(ws.root / "o")], 2,
     ["/dev/zero", "a device, not a regular file"]),
    ("input-file-a-fifo", _fifo, 2, ["in.csv", "a FIFO, not a regular file"]),
    ("scenario-ssp-dev-zero", _device_ssp, 2, ["zero.ssp", "a device, not a regular file"]),
    # --- messages ----------------------------------------------------------------------------
    ("python-constructor-raises", lambda ws: _box_run(ws, "Refuses"), 2,
     ["components.b.python", "cannot describe its variables", "no licence"]),
    ("python-get-real-too-few-values", lambda ws: _box_run(ws, "Short"), 1,
     ["b at t=0", "get_real returned 0 values for the 1 variables y"]),
    ("python-get-real-strings", lambda ws: _box_run(ws, "Strings"), 1,
     ["b at t=0", "get_real returned 'abc' (a str) for y, a Real"]),
    ("plot-a-mathtext-column", lambda ws: ["plot", str(_results_folder(ws, "p.$\\frac{$")),
                                           "--vars", "p.$\\frac{$"], 0, ["vars.png"]),
    ("plot-an-unknown-plug-in", lambda ws: ["plot", str(_results_folder(
        ws, "p.y", {"scenario": {"metrics": "nosuch"}}))], 2,
     ["summary.json", "'nosuch'", "not installed"]),
    ("output-interval-1e308", lambda ws: ["run", str(ws.scenario()), "--output-interval",
                                          "1e308", "--out", str(ws.root / "o")], 2,
     ["--output-interval", "1e+308"]),
    ("input-file-with-a-bom", lambda ws: _input_run(ws, b"\xef\xbb\xbftime,p.u\n0,1\n"), 2,
     ["in.csv", "byte-order mark"]),
    ("input-file-semicolons", lambda ws: _input_run(ws, "time;p.u\n0;1\n"), 2,
     ["in.csv", "semicolons", "comma-separated"]),
    ("input-file-a-string-column", lambda ws: _input_run(
        ws, "time,a.label\n0,1\n", system=ws.system({"a": "probe3"})), 2,
     ["in.csv", "a.label is a String"]),
    # --- issue 37: a run option's bad value names its flag; whole steps are exact ---------
    ("stop-time-a-billionth-past-a-step", lambda ws: ["run", str(ws.scenario()),
                                                      "--stop-time", "1.000000001"], 2,
     ["s.yaml: --stop-time 1.000000001: must be a whole number of steps", "use 1 or 1.1"]),
    ("output-interval-float-noise", lambda ws: ["run", str(ws.scenario()), "--output-interval",
                                                "0.30000000000000004"], 2,
     ["--output-interval 0.30000000000000004: must be a whole number", "use 0.3 or 0.4"]),
    ("relative-tolerance-2", lambda ws: ["run", str(ws.scenario()), "--relative-tolerance",
                                         "2"], 2,
     ["s.yaml: --relative-tolerance 2.0: must be a number between 0 and 1"]),
    ("record-an-unknown-instance", lambda ws: ["check", str(ws.scenario()), "--record",
                                               "q.y"], 2,
     ["s.yaml: --record q.y: unknown component 'q'"]),
    ("seed-negative", lambda ws: ["check", str(ws.scenario()), "--seed", "-1"], 2,
     ["s.yaml: --seed -1: must be an integer in [0, 2^32)"]),
]


def test_the_table_covers_the_audit():
    assert len(CASES) >= 25 and len({c[0] for c in CASES}) == len(CASES)


def _outside(snapshot: dict, code: int) -> dict:
    """What a command may not change: for one that ran (exit 0 or 1), anything outside its
    output folder o/; for one refused, anything at all."""
    snapshot = {k: v for k, v in snapshot.items() if k != "MARKER"}  # (checked on its own)
    if code not in (0, 1):
        return snapshot
    return {k: v for k, v in snapshot.items() if not k.startswith("ws/o/") and k != "ws/o"}


@pytest.mark.parametrize("case, build, code, needles", CASES, ids=[c[0] for c in CASES])
def test_hostile_input(case, build, code, needles, workspace, capsys, monkeypatch):
    ws = workspace
    marker = ws.root.parent / "MARKER"
    monkeypatch.setenv("PROBE_MARKER", str(marker))  # the user's modules write it on import
    if "dither" in case:
        ours()
    argv = build(ws)
    marker.unlink(missing_ok=True)  # (a build may have imported comp.py itself)
    before = _outside(_snapshot(ws.root.parent), code)
    capsys.readouterr()
    assert main(argv) == code
    captured = capsys.readouterr()
    err = captured.err.strip()
    said = err if code else captured.out
    if code:
        assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert not any(ord(c) < 32 for c in err), repr(err)  # no raw terminal escape
    for needle in needles:
        assert needle in said, f"{needle!r} not in {said!r}"
    assert _outside(_snapshot(ws.root.parent), code) == before  # nothing else created or changed
    if argv[0] not in ("run", "live"):  # (which run the system's code, as documented)
        assert not marker.exists()  # looking ran no code of the user's files
    if code == 1:  # a runtime failure: the run's folder says so
        summary = json.loads((ws.root / "o" / "summary.json").read_text())
        assert summary["status"] == "failed" and summary["failure"]["component"] == "b"


# --- looking runs no code: the static read, and --import ------------------------------------
def test_the_static_read_refuses_what_cannot_be_a_component_and_runs_nothing(workspace,
                                                                          monkeypatch):
    from cosim.errors import ConfigError
    from cosim.python_source import locate

    ws = workspace
    marker = ws.root / "MARKER"
    monkeypatch.setenv("PROBE_MARKER", str(marker))
    ws.file("comp.py", COMPONENTS)
    assert locate("comp.py:Box", ws.root, "w") == ws.root / "comp.py"
    assert locate("fmus.lidar_esc_pid:SpeedController", ws.root, "w").name == \
        "lidar_esc_pid.py"
    for ref, said in (("comp.py:Nope", "defines no class Nope"),
                      ("pygments.__main__:Box", "program entry"),
                      ("json.decoder:JSONDecoder", "standard-library"),
                      ("no_such_package.mod:X", "no module")):
        with pytest.raises(ConfigError, match=said):
            locate(ref, ws.root, "w")
    assert not marker.exists()


def test_import_reads_the_variables_and_says_the_code_ran(workspace, capsys, monkeypatch):
    ws = workspace
    marker = ws.root / "MARKER"
    monkeypatch.setenv("PROBE_MARKER", str(marker))
    system = _box(ws)
    assert main(["check-system", "--import", str(system)]) == 0
    assert "parameters gain, flag [Boolean], label [String]" in capsys.readouterr().out
    assert marker.exists()


# --- data loss: run.json lists what its run created -----------------------------------------
def test_run_json_lists_each_file_once_it_exists_and_overwrite_removes_only_those(workspace):
    ws = workspace
    out = ws.root / "o"
    sc = ws.scenario("parameters: {p.mode: 2}\n", stop=0.5)  # mode 2 logs: fmu.log
    assert main(["run", str(sc), "--checkpoint-every", "0.2", "--out", str(out)]) == 0
    listed = json.loads((out / "run.json").read_text())["files"]
    assert sorted(listed) == ["checkpoint.json", "fmu.log", "results.csv", "run.json",
                              "summary.json"]
    assert main(["plot", str(out), "--vars", "p.y"]) == 0  # plot's own file joins the list
    assert "vars.png" in json.loads((out / "run.json").read_text())["files"]
    ws.file("o/notes.txt", "mine\n")
    assert main(["run", str(ws.scenario(stop=0.3)), "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "results.csv", "run.json",
                                                     "summary.json"]


def test_an_older_run_json_listing_every_name_claims_only_what_its_run_wrote(workspace,
                                                                             capsys):
    """A run.json of format 1 lists all eight names: its run certainly wrote its results and
    summary (and its checkpoint only with --checkpoint-every); a vars.png or session.yaml of
    the user's beside it is refused by name, never removed."""
    from cosim.outdir import RUN_FILES

    ws = workspace
    out = ws.root / "o"
    assert main(["run", str(ws.scenario()), "--out", str(out)]) == 0
    doc = json.loads((out / "run.json").read_text())
    doc.pop("format", None)
    doc["files"] = list(RUN_FILES)
    (out / "run.json").write_text(json.dumps(doc))
    ws.user_files("o", "vars.png", "checkpoint.json")
    capsys.readouterr()
    assert main(["run", str(ws.scenario()), "--out", str(out), "--overwrite"]) == 2
    assert "checkpoint.json, vars.png" in capsys.readouterr().err
    assert (out / "vars.png").read_text() == "the user's own\n"


# --- exposure: --host -------------------------------------------------------------------------
def test_every_interface_prints_a_warning_and_the_real_urls(workspace, recwarn):
    from cosim.live.run import live

    ws = workspace
    urls: list[str] = []

    def stop(server) -> None:
        server.control.stop("the test stops it")
        server.closed.set()

    summary = live(ws.scenario(), ws.root / "o", host="0.0.0.0", say=urls.append,
                   on_ready=stop, grace_s=0.01, paused=True)
    assert summary["status"] == "stopped"
    warned = [str(w.message) for w in recwarn if "--host" in str(w.message)]
    assert len(warned) == 1 and "every IPv4 interface" in warned[0]
    assert urls[-1].startswith("http://127.0.0.1:") and "0.0.0.0" not in " ".join(urls)
    assert len({u.split("/?token=")[1] for u in urls}) == 1  # one token, every address


# --- wrong answers: session files that replay exactly ----------------------------------------
def _live_to_the_end(scenario: Path, out: Path, **kwargs) -> dict:
    """A live run of ``scenario`` at full pace to its end, no page but the start signal."""
    from cosim.live.run import live

    def go(server) -> None:
        server.control.page_connected()
        server.closed.set()

    return live(scenario, out, pace="max", say=lambda url: None, on_ready=go, grace_s=0.01,
                **kwargs)


def test_a_scenario_name_holding_a_newline_stays_a_name_in_session_yaml(workspace):
    """The name went raw into the comment: 'x\nsteps: {p: 0.2}' became a key, and the
    replay stepped p every 0.2 s."""
    from cosim.run import run_scenario

    ws = workspace
    sc = ws.scenario("record: [p.y]\n", name="x\nsteps: {p: 0.2}\n#.yaml")
    assert _live_to_the_end(sc, ws.root / "live")["status"] == "completed"
    session = ws.root / "live" / "session.yaml"
    assert "steps" not in yaml.safe_load(session.read_text())
    run_scenario(session, ws.root / "replay", progress=False, plot=False)
    assert (ws.root / "replay" / "results.csv").read_bytes() == \
        (ws.root / "live" / "results.csv").read_bytes()


@pytest.mark.filterwarnings("ignore::cosim.errors.SystemWarning")  # p.y, q.u: no units
def test_a_session_replays_its_algorithm_and_swaps_from_the_document(workspace):
    """Jacobi and a swapped component: the replay, with no flag, gives the live run's rows;
    the same file on Gauss-Seidel would not (two chained probes differ by one step)."""
    from cosim.run import run_scenario

    ws = workspace
    system = ws.system({"p": "probe", "q": "probe"}, ["p.y -> q.u"])
    sc = ws.scenario("events: [{t: 0.5, set: {p.u: 5.0}}]\n", system=system)
    summary = _live_to_the_end(sc, ws.root / "live", algorithm="jacobi",
                               swaps={"p": str(ws.fmus["probe"])})
    assert summary["status"] == "completed"
    replay = ws.root / "replay"
    run_scenario(ws.root / "live" / "session.yaml", replay, progress=False, plot=False)
    assert (replay / "results.csv").read_bytes() == \
        (ws.root / "live" / "results.csv").read_bytes()
    other = ws.root / "gs"
    run_scenario(ws.root / "live" / "session.yaml", other, algorithm="gauss-seidel",
                 progress=False, plot=False)
    assert (other / "results.csv").read_bytes() != (replay / "results.csv").read_bytes()


# --- live values: types, the spare instance, the caps, the messages -------------------------
def _control(ws: Workspace, probe=None):
    from cosim.live.control import LiveControl
    from cosim.scenario import load_scenario

    return LiveControl(load_scenario(ws.scenario(system=_box(ws))), probe=probe)


@pytest.mark.parametrize("ref, value", [("b.flag", [1]), ("b.flag", {"x": 1}),
                                        ("b.flag", 0.5), ("b.flag", 2), ("b.flag", None),
                                        ("b.gain", "1_000"), ("b.gain", True),
                                        ("b.gain", float("inf"))])
def test_the_page_refuses_what_is_not_a_value_of_the_type(workspace, ref, value):
    _, why = _control(workspace).request({ref: value})
    assert why and ("not a valid" in why or "not a finite" in why), why


def test_the_page_takes_true_false_0_and_1_for_a_boolean(workspace):
    control = _control(workspace)
    for value in (True, False, 0, 1, "true", "0"):
        assert control.request({"b.flag": value})[1] is None


def test_a_change_that_breaks_the_next_step_is_refused_and_the_run_is_undisturbed(workspace):
    """p.mode 1 makes the probe's y NaN: accepted by the initialization alone, it failed the
    run. Tried for one step on a spare instance (the running one's state loaded into it), it
    is refused; the run's rows are those of the same run without the page."""
    from cosim.run import run_scenario

    from .test_live import run_live

    ws = workspace
    sc = ws.scenario("record: [p.y]\n", stop=2.0)
    seen = {}

    async def drive(page) -> None:
        for _ in range(3):
            await page.send(cmd="step")
        await page.until(lambda p: len(p.rows) >= 4 and p.state.get("held_at") == p.t())
        reply = await page.set("p.mode", 1)
        assert reply["type"] == "queued"  # type and range are fine: only the component can say
        await page.until(lambda p: p.note("rejected", reply["id"]))
        seen["reason"] = page.note("rejected", reply["id"])["reason"]
        await page.send(cmd="resume")
        await page.until(lambda p: any(n["kind"] == "ended" for n in p.notes))

    summary = run_live(ws.root.parent, drive, scenario=sc, pace="max", paused=True)
    assert summary["status"] == "completed" and "output y is nan" in seen["reason"]
    run_scenario(sc, ws.root / "plain", progress=False, plot=False)
    assert (ws.root.parent / "live" / "results.csv").read_bytes() == \
        (ws.root / "plain" / "results.csv").read_bytes()


def test_at_most_100_changes_wait_while_the_run_tries_them(workspace):
    """The cap counted only the queue: while a batch was being tried, 100 more came in."""
    from cosim.live.control import MAX_PENDING

    entered, release = threading.Event(), threading.Event()

    def slow_probe(values, current, t=None):
        entered.set()
        release.wait()
        return None

    control = _control(workspace, probe=slow_probe)
    for i in range(MAX_PENDING):
        assert control.request({"b.gain": float(i)})[1] is None
    control.pause()
    control.step()  # one step granted: between_steps returns once the batch is tried
    worker = threading.Thread(target=control.between_steps, args=(0.0,))
    worker.start()
    entered.wait(timeout=60)
    refused = [control.request({"b.gain": 1.0})[1] for _ in range(50)]
    release.set()
    worker.join(timeout=60)
    assert all(r and "already waiting" in r for r in refused)
    assert len(control.accepted) == MAX_PENDING


def test_the_page_cannot_grow_session_yaml_past_what_a_replay_reads(workspace, monkeypatch):
    """60 kB strings: 10,000 changes of them made a session.yaml of 600 MB (the replay reads
    10 MB); here the bound is 200 kB, so the fourth is refused."""
    from cosim.live import control as control_module

    monkeypatch.setattr(control_module, "MAX_SESSION_BYTES", 200_000, raising=False)
    control = _control(workspace)
    answers = [control.request({"b.label": f"{i}" * 60_000})[1] for i in range(1, 9)]
    assert answers[:2] == [None, None] and answers[-1], answers
    assert "session.yaml would outgrow" in next(a for a in answers if a)


@pytest.mark.parametrize("message", [
    '{"cmd": ["pause"]}', '{"cmd": {"x": 1}}', '{"cmd": "pace", "pace": ["x1"]}',
    '{"cmd": "pace", "pace": {"a": 1}}', "[" * 5000 + "]" * 5000,
    '{"cmd": "set", "values": ' + '{"a": ' * 20 + "1" + "}" * 21, '"just a string"', "{"])
def test_a_malformed_message_gets_an_error_reply_and_the_page_stays(workspace, message):
    from cosim.live.server import LiveServer

    control = _control(workspace)
    server = LiveServer(control, control.scenario)
    reply = server.command(message)
    assert reply["type"] == "error" and reply["reason"]


# --- in-process components: a signal stops a hung step -------------------------------------
@pytest.mark.parametrize("signals", [f"{int(signal.SIGTERM)}",
                                     f"{int(signal.SIGINT)},{int(signal.SIGINT)}"],
                         ids=["sigterm-once", "sigint-twice"])
def test_a_hung_step_yields_to_a_signal(workspace, monkeypatch, capsys, signals):
    """do_step sends the signal(s) to its own process, then sleeps for 10 minutes: one
    SIGTERM interrupts it after STEP_GRACE_S, a second SIGINT at once; exit 130, status
    interrupted, the rows so far kept."""
    from cosim import run as run_module

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    monkeypatch.setattr(run_module, "STEP_GRACE_S", 0.2, raising=False)
    monkeypatch.setenv("HANG_SIGNALS", signals)
    assert main(_box_run(workspace, "Hangs")) == 130
    summary = json.loads((workspace.root / "o" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps_done"] == 3
    assert "interrupted" in capsys.readouterr().err


# --- bounds that hold -------------------------------------------------------------------------
def test_plot_reads_8_bytes_a_value(workspace):
    """It kept a Python list of floats a row, about 46 bytes a value."""
    import tracemalloc

    from cosim.safefs import Folder
    from lidar_esc.replot import read_results

    ws = workspace
    rows = 50_000
    ws.file("o/results.csv", "time,a,b\n" + "".join(f"{i * 0.1!r},{i * 1.5!r},{-i!r}.25\n"
                                                    for i in range(rows)))
    with Folder.open(ws.root / "o") as folder:
        tracemalloc.start()
        try:
            cols = read_results(folder)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert len(cols["b"]) == rows and cols["b"][-1] == -(rows - 1) - 0.25
    assert peak / (3 * rows) < 20, peak / (3 * rows)  # arrays grow by doubling: at most 16


def test_a_100000_run_sweep_marker_is_read_back(tmp_path):
    """sweep.json of 10,000 runs (1.6 MB) outgrew the 1 MB cap and the sweep could not
    resume; its record now grows by one run id a run, and its bound with the sweep limit."""
    from types import SimpleNamespace

    from cosim import outdir
    from cosim.safefs import Folder
    from cosim.sweep import folder as sweep_folder
    from cosim.sweep.spec import MAX_RUNS

    runs = [SimpleNamespace(run_id=f"{'x' * 80}-{i:08x}") for i in range(MAX_RUNS)]
    sweep = SimpleNamespace(path=tmp_path / "sw.yaml", base=tmp_path / "base.yaml",
                            axes=["p.a"], runs=runs)
    with Folder.open(tmp_path / "o", create=True) as folder:
        sweep_folder.mark(folder, sweep_folder.record(sweep), ["summary.csv"])
        assert (tmp_path / "o" / "sweep.json").stat().st_size > outdir.MAX_MARKER_BYTES
        doc = sweep_folder.claim(folder, False)  # what a resumed sweep reads first
    assert len(doc["runs"]) == MAX_RUNS


# --- messages ---------------------------------------------------------------------------------
def test_too_many_open_files_is_a_runtime_failure_not_an_invalid_fmu(workspace, capsys):
    """`ulimit -n 5` was reported as an invalid modelDescription.xml."""
    import resource

    fmu = workspace.fmus["probe"]
    assert main(["info", str(fmu)]) == 0  # every module it needs is imported now
    capsys.readouterr()
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    lowest = os.open(os.devnull, os.O_RDONLY)  # the number the next file would get
    os.close(lowest)
    # One file at a time: the archive's checks pass, FMPy's schema (opened while it holds
    # the archive) does not load.
    resource.setrlimit(resource.RLIMIT_NOFILE, (lowest + 1, hard))
    try:
        code = main(["info", str(fmu)])
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    err = capsys.readouterr().err
    assert code == 1 and "Too many open files" in err and "invalid" not in err, err


def test_sigterm_while_the_container_is_built_exits_130_and_leaves_nothing(workspace,
                                                                          monkeypatch, capsys):
    """The audit saw exit 0; here a SIGTERM that lands inside the container's build (FMPy's
    create_container_fmu) ends the export as Ctrl-C does."""
    from fmpy.container_fmu import cli as container_cli

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    ours()
    real = container_cli.create_container_fmu

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(container_cli, "create_container_fmu", terminated)
    assert main(["export", "--container", "--out", str(workspace.root / "e"), "--scenario",
                 str(LOOP)]) == 130
    assert capsys.readouterr().err.strip() == "lidar-esc: interrupted"
    assert not (workspace.root / "e").exists()


# --- the suite itself -------------------------------------------------------------------------
def test_a_file_another_process_writes_is_read_whole(tmp_path):
    """The dask fixture read scheduler.json as soon as it existed, and got ''."""
    from .processes import json_written

    path = tmp_path / "scheduler.json"
    sign = json_written(path, "address")
    assert sign() is None
    path.write_text("")
    assert sign() is None
    path.write_text('{"addr')
    assert sign() is None
    path.write_text('{"address": "tcp://127.0.0.1:1"}')
    assert sign() == {"address": "tcp://127.0.0.1:1"}


def test_a_fixtures_processes_are_stopped_however_its_set_up_ends():
    """The dask fixture's failed set-up left its scheduler running."""
    import subprocess
    import sys

    from .processes import reaped

    with pytest.raises(RuntimeError), reaped() as procs:
        procs.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"]))
        raise RuntimeError("the set-up failed")
    assert procs[0].poll() is not None
