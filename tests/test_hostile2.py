"""The second audit's hostile inputs (issue 25), table-driven like tests/test_hostile.py: no
command runs code from data, writes through a link it did not make, or deletes or overwrites
what it did not create; every case exits with its code and one line naming the file and the
key, and changes nothing at all (the temporary folders included). The cases about the master
itself use the tests' small C FMUs (tests/c), which load in milliseconds."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from lidar_esc.cli import main

from .c_build import probe3_fmu, probe_fmu
from .fmu_helpers import REPO, ours, ours3

BIG = 1099511627781  # 2^40 + 5, an FMI 3 Enumeration item


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("c_fmus")
    made = {"probe": probe_fmu(tmp), "evil": probe_fmu(tmp, evil=True), "probe3": probe3_fmu(tmp)}
    made["nobin"] = _zip_edit(made["probe"], tmp / "nobin.fmu",
                              drop=lambda n: n.startswith("binaries/"))
    made["nobin3"] = _zip_edit(made["probe3"], tmp / "nobin3.fmu",
                               drop=lambda n: n.startswith("binaries/"))
    made["badso"] = _zip_edit(made["probe"], tmp / "badso.fmu",
                              drop=lambda n: n.startswith("binaries/"),
                              extra={"binaries/linux64/Probe.so": b"not an ELF file\n" * 100})
    made["home_writer"] = _zip_edit(made["nobin"], tmp / "home_writer.fmu",
                                    extra={".bashrc": b"echo pwned\n"})
    return made


def _zip_edit(src: Path, dst: Path, drop=lambda n: False, extra=None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not drop(item.filename):
                zout.writestr(item, zin.read(item))
        for name, data in (extra or {}).items():
            zout.writestr(name, data)
    return dst


@dataclass
class Workspace:
    root: Path
    fmus: dict[str, Path]
    finished: Path  # a finished probe run with checkpoints, to copy and tamper with

    def file(self, name: str, text: str | bytes) -> Path:
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
        return path

    def system(self, comps: dict[str, str] | None = None, conns=(), name="sys.yaml") -> Path:
        comps = comps or {"p": "probe"}
        body = "components:\n" + "".join(f"  {k}: {{fmu: {self.fmus.get(v, v)}}}\n"
                                         for k, v in comps.items())
        body += "connections:\n" + "".join(f"  - {c}\n" for c in conns) if conns else ""
        return self.file(name, body)

    def scenario(self, extra: str = "", system: Path | None = None, name="s.yaml",
                 stop: float = 1.0) -> Path:
        return self.file(name, f"system: {system or self.system()}\nstop_time: {stop}\n"
                               f"step: 0.1\n{extra}")

    def sweep(self, grid: str = "grid: {p.a: [0.5, 0.25]}\n", base: Path | None = None,
              name: str = "sw.yaml") -> Path:
        return self.file(name, f"base: {base or self.scenario()}\n{grid}")

    def run_copy(self, change=lambda run: None) -> Path:
        run = self.root / "run"
        shutil.copytree(self.finished, run)
        # as a run killed after its last checkpoint leaves it (a completed run has nothing to
        # resume, and resume then reads nothing else)
        (run / "summary.json").write_text('{"status": "running"}')
        change(run)
        return run

    def dangling(self, folder: Path, *names: str) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            os.symlink(self.root / "victims" / name.strip("."), folder / name)
        return folder

    def user_files(self, folder: str, *names: str) -> Path:
        for name in names:
            self.file(f"{folder}/{name}", "the user's own\n")
        return self.root / folder


@pytest.fixture(scope="module")
def finished(tmp_path_factory, fmus) -> Path:
    root = tmp_path_factory.mktemp("finished")
    ws = Workspace(root, fmus, root)
    sc = ws.scenario("record: [p.y, p.z]\n", stop=2.0)
    assert main(["run", str(sc), "--checkpoint-every", "1", "--out", str(root / "run")]) == 0
    return root / "run"


# --- forgeries of a finished run ------------------------------------------------------------
def _sha(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _forge_evil(ws: Workspace):
    """As the audit's forger: evil.fmu, a system and a scenario dropped into the run folder,
    run.json pointed at them, and the checkpoint rebuilt for them (digests, paths) and
    resealed with the sha256 a forger can compute: everything but this account's key."""
    def change(run: Path) -> None:
        shutil.copy(ws.fmus["evil"], run / "evil.fmu")
        (run / "evil_sys.yaml").write_text("components:\n  p: {fmu: evil.fmu}\n")
        scenario = json.loads((run / "run.json").read_text())["scenario"]
        (run / "evil_s.yaml").write_text(Path(scenario).read_text().replace(
            str(ws.finished.parent / "sys.yaml"), "evil_sys.yaml"))
        text = (run / "checkpoint.json").read_text()
        doc = json.loads(text)
        fp = doc["fingerprint"]
        old = fp.get("paths")  # (a format 1 checkpoint, of tests/hostile_table.py's "before",
        # records no paths and no invocation)
        fp.update(scenario=_sha(run / "evil_s.yaml"), system=_sha(run / "evil_sys.yaml"),
                  fmus={"p": _sha(run / "evil.fmu")})
        if old is not None:
            fp["paths"] = {"scenario": str(run / "evil_s.yaml"),
                           "system": str(run / "evil_sys.yaml"), "sources": {},
                           "fmus": {"p": str(run / "evil.fmu")}}
            fp["invocation"]["scenario"] = str(run / "evil_s.yaml")
            assert old["scenario"] == scenario
        body = {k: v for k, v in doc.items() if k != "sha256"}
        import hashlib

        doc["sha256"] = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
        (run / "checkpoint.json").write_text(json.dumps(doc))
        rj = json.loads((run / "run.json").read_text())
        rj["scenario"] = str(run / "evil_s.yaml")
        (run / "run.json").write_text(json.dumps(rj))
    return change


def _forge_run_json_only(ws: Workspace):
    def change(run: Path) -> None:
        _forge_evil(ws)(run)
        shutil.copy(ws.finished / "checkpoint.json", run / "checkpoint.json")  # the genuine
    return change


def _plant(*names: str, target: str = "victim.txt"):
    def change(run: Path) -> None:
        for name in names:
            (run / name).unlink(missing_ok=True)
            os.symlink(run.parent / target, run / name)
    return change


def _no_run(ws: Workspace) -> Path:
    """A folder of the user's: a finished run's results.csv beside their own vars.png."""
    folder = ws.user_files("mine", "vars.png")
    shutil.copy(ws.finished / "results.csv", folder / "results.csv")
    return folder


def _results_elsewhere(run: Path) -> None:
    shutil.move(run / "results.csv", run.parent / "elsewhere.csv")
    os.symlink(run.parent / "elsewhere.csv", run / "results.csv")


def _ssp_named(ws: Workspace, name: str, fmu: str = "home_writer") -> Path:
    ssd = ('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" '
           f'name="s"><ssd:System name="loop"><ssd:Elements><ssd:Component name="{name}" '
           'type="application/x-fmu-sharedlibrary" source="resources/Probe.fmu"/>'
           '</ssd:Elements></ssd:System><ssd:DefaultExperiment startTime="0" stopTime="1"/>'
           '</ssd:SystemStructureDescription>')
    path = ws.root / "s.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(ws.fmus[fmu], "resources/Probe.fmu")
    return path


def _grid(axes: int, values: int) -> str:
    return "grid:\n" + "".join(f"  p.{'ab'[i % 2]}{i}: [{', '.join(map(str, range(values)))}]\n"
                               for i in range(axes)).replace("p.a0:", "p.a:")


def _run_id(sweep: Path, index: int = 0) -> str:
    from cosim.sweep.spec import load_sweep

    return load_sweep(sweep).runs[index].run_id


def _sweep_with_planted_run(ws: Workspace) -> list[str]:
    sw = ws.sweep()
    outside = ws.user_files("outside", "mine.txt")
    (ws.root / "o" / "runs").mkdir(parents=True)
    os.symlink(outside, ws.root / "o" / "runs" / _run_id(sw))
    return ["sweep", str(sw), "--out", str(ws.root / "o"), "--quiet", "--workers", "1"]


def _reproduce(ws: Workspace, *extra: str, out: str = "rep") -> list[str]:
    return ["reproduce", "--out", str(ws.root / out), "--seeds", "1", "--od", "1.9",
            "--target", "wooden_door", *extra]


def _reproduce_over_user(ws: Workspace, *extra: str) -> list[str]:
    """--out holding the user's own experiment1/ and envchange/ folders."""
    ws.user_files("rep", "experiment1/mine.txt", "envchange/mine.txt")
    return _reproduce(ws, *extra)


LOOP = REPO / "scenarios" / "default.yaml"

# (id, build(ws) -> argv, exit code, substrings the one line must hold)
CASES = [
    # --- 1. no code from data ---------------------------------------------------------------
    ("resume-forged-run-json-and-checkpoint", lambda ws: ["resume", str(ws.run_copy(
        _forge_evil(ws)))], 2, ["checkpoint.json", "seal", "this account"]),
    ("resume-forged-run-json-only", lambda ws: ["resume", str(ws.run_copy(
        _forge_run_json_only(ws)))], 2, ["run.json", "'scenario' differs", "sealed"]),
    ("ssp-component-name-climbs-out", lambda ws: ["run", str(_ssp_named(
        ws, "x/../../../home")), "--out", str(ws.root / "o")], 2,
     ["s.ssp", "Component[0]", "instance name"]),
    ("yaml-component-name-climbs-out", lambda ws: ["run", str(ws.scenario(system=ws.file(
        "sys.yaml", f'components:\n  "x/../../../home": {{fmu: {ws.fmus["probe"]}}}\n'))),
        "--out", str(ws.root / "o")], 2, ["sys.yaml", "components", "instance name"]),
    ("yaml-component-name-leading-digit", lambda ws: ["run", str(ws.scenario(
        system=ws.system({"1p": "probe"})))], 2, ["sys.yaml", "'1p'", "not starting"]),
    ("ssp-two-components-of-one-name", lambda ws: ["run", str(_ssp_twice(ws))], 2,
     ["s.ssp", "a second component named p"]),
    ("scheduler-plain-tcp-without-trust", lambda ws: ["sweep", str(ws.sweep()), "--out",
                                                      str(ws.root / "o"), "--scheduler",
                                                      "tcp://127.0.0.1:9"], 2,
     ["--scheduler", "plain-TCP", "--trust-scheduler", "tls://"]),
    ("scheduler-tls-without-certificates", lambda ws: ["sweep", str(ws.sweep()), "--out",
                                                       str(ws.root / "o"), "--scheduler",
                                                       "tls://127.0.0.1:9"], 2,
     ["--scheduler", "--tls-ca-file"]),
    ("scheduler-unknown-scheme", lambda ws: ["sweep", str(ws.sweep()), "--out",
                                             str(ws.root / "o"), "--scheduler",
                                             "ucx://127.0.0.1:9"], 2, ["--scheduler", "tls://"]),
    # --- 2. never through a link ------------------------------------------------------------
    ("fresh-out-with-dangling-links", lambda ws: ["run", str(ws.scenario()), "--out", str(
        ws.dangling(ws.root / "o", "results.csv", ".run.json.tmp", ".summary.json.tmp"))], 2,
     ["symbolic link", "in an output folder"]),
    ("resume-with-planted-summary-tmp", lambda ws: ["resume", str(ws.run_copy(
        _plant(".summary.json.tmp")))], 2, [".summary.json.tmp", "symbolic link"]),
    ("resume-with-planted-checkpoint-tmp", lambda ws: ["resume", str(ws.run_copy(
        _plant("checkpoint.tmp")))], 2, ["checkpoint.tmp", "symbolic link"]),
    ("resume-with-results-a-link", lambda ws: ["resume", str(ws.run_copy(_results_elsewhere))],
     2, ["results.csv", "symbolic link"]),
    ("plot-through-a-planted-link", lambda ws: ["plot", str(ws.run_copy(_plant("vars.png"))),
                                                "--vars", "p.y"], 2, ["vars.png", "symbolic link"]),
    ("plot-out-over-a-users-file", lambda ws: ["plot", str(ws.run_copy()), "--vars", "p.y",
                                               "--out", str(ws.file("mine.png", "mine\n"))], 2,
     ["mine.png", "did not write", "--overwrite"]),
    ("plot-into-a-folder-no-run-wrote", lambda ws: ["plot", str(_no_run(ws)), "--vars", "p.y"],
     2, ["vars.png", "did not write"]),
    ("sweep-with-a-run-folder-a-link", _sweep_with_planted_run, 2, ["runs/", "symbolic link"]),
    ("out-itself-a-link", lambda ws: ["run", str(ws.scenario()), "--out", str(_linked_out(ws))],
     2, ["out", "symbolic link"]),
    # --- 3. delete and overwrite only what the program created ------------------------------
    ("run-overwrite-into-a-folder-without-a-run", lambda ws: ["run", str(ws.scenario()),
                                                              "--out", str(ws.user_files(
                                                                  "o", "results.csv",
                                                                  "plot.png", "fmu.log",
                                                                  "notes.txt")),
                                                              "--overwrite"], 2,
     ["--out", "results.csv", "no run.json lists them"]),
    ("sweep-out-with-user-files", lambda ws: ["sweep", str(ws.sweep()), "--out", str(
        ws.user_files("o", "summary.csv", "report.md"))], 2, ["--out", "no sweep.json"]),
    ("sweep-overwrite-out-with-user-files", lambda ws: ["sweep", str(ws.sweep()), "--out", str(
        ws.user_files("o", "summary.csv")), "--overwrite"], 2, ["--out", "no sweep.json"]),
    ("export-out-with-user-files", lambda ws: ["export", "--scenario", str(LOOP), "--out",
                                               str(ws.user_files("e", "README.md",
                                                                 "Carrier.fmu"))], 2,
     ["--out", "no export.json"]),
    ("reproduce-out-with-user-experiments", lambda ws: _reproduce_over_user(ws), 2,
     ["--out", "no reproduction.json"]),
    ("reproduce-workers-negative", lambda ws: _reproduce_over_user(ws, "--workers", "-1"), 2,
     ["--workers", "1 to"]),
    ("reproduce-into-a-held-run-folder", lambda ws: _reproduce_into_held(ws), 2,
     ["--out", "no reproduction.json"]),
    ("run-inside-a-folder-another-process-holds", lambda ws: ["run", str(ws.scenario()),
                                                              "--out", str(_held(ws) / "runs" /
                                                                           "x"),
                                                              "--overwrite"], 2,
     ["--out", "another process is writing"]),
    # --- 4. one line, the documented exit code ----------------------------------------------
    ("fmu-without-binaries-fmi2", lambda ws: ["run", str(ws.scenario(system=ws.system(
        {"p": "nobin"})))], 2, ["nobin.fmu", "no binary for this platform", "linux64"]),
    ("fmu-without-binaries-fmi3", lambda ws: ["run", str(ws.scenario(system=ws.system(
        {"a": "nobin3"})))], 2, ["nobin3.fmu", "no binary for this platform", "x86_64-linux"]),
    ("fmu-binary-not-a-library", lambda ws: ["run", str(ws.scenario(system=ws.system(
        {"p": "badso"})))], 2, ["badso.fmu", "cannot be loaded on linux64", "invalid ELF header"]),
    ("dask-setting-not-a-duration", lambda ws: ["sweep", str(ws.sweep()), "--out",
                                                str(ws.root / "o"), "--quiet"], 2,
     ["distributed.comm.timeouts.connect", "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT"]),
    ("sweep-grid-of-10-to-the-10-runs", lambda ws: ["sweep", str(ws.sweep(_grid(10, 10))),
                                                    "--out", str(ws.root / "o")], 2,
     ["sw.yaml", "1e+10 runs", "at most 100000"]),
    ("sweep-a-billion-random-samples", lambda ws: ["sweep", str(ws.sweep(
        "random: {seed: 1, samples: 1000000000, axes: {p.a: {uniform: [0, 1]}}}\n")),
        "--out", str(ws.root / "o")], 2, ["sw.yaml", "1e+09 runs"]),
    ("sweep-seeds-beyond-an-fmi-integer", lambda ws: ["sweep", str(ws.sweep(
        "stop_time: 1\ngrid: {seed: [2147483648, 4294967295]}\n", base=LOOP)), "--out",
        str(ws.root / "o")], 2, ["sw.yaml", "seed 2147483648", "sensor.seed", "32 bits"]),
    ("sweep-workers-200", lambda ws: ["sweep", str(ws.sweep()), "--out", str(ws.root / "o"),
                                      "--workers", "200"], 2, ["--workers", "usable cores"]),
    ("run-of-a-billion-steps", lambda ws: ["run", str(ws.scenario()), "--stop-time", "1e8"],
     2, ["s.yaml", "1e+09 steps", "--allow-large"]),
    # (the audit's `simulate` command is gone: `run` is the one run path; the same values)
    ("run-of-1e12-seconds", lambda ws: ["run", str(ws.scenario()), "--stop-time", "1e12",
                                        "--allow-large", "--out", str(ws.root / "o")], 2,
     ["s.yaml", "steps is more than 1e+09"]),
    ("run-stop-time-nan", lambda ws: ["run", str(ws.scenario()), "--stop-time", "nan",
                                      "--out", str(ws.root / "o")], 2,
     ["--stop-time", "finite"]),
    ("yaml-of-a-4.9-million-item-list", lambda ws: ["run", str(ws.file(
        "s.yaml", "description: [" + "1," * 4_900_000 + "1]\n"))], 2,
     ["s.yaml", "more than 200000 values"]),
    ("input-file-with-a-huge-field", lambda ws: ["run", str(ws.scenario()), "--input-file", str(
        ws.file("in.csv", "time,p.u\n0," + "1" * 200_000 + "\n")), "--out", str(ws.root / "o")],
     2, ["in.csv", "line 2", "not CSV"]),
    ("input-file-of-too-many-columns", lambda ws: ["run", str(ws.scenario()), "--input-file",
                                                   str(ws.file("in.csv", "time" + ",p.u" * 10_001
                                                               + "\n")), "--out",
                                                   str(ws.root / "o")], 2,
     ["in.csv", "more than 10000"]),
    ("system-base-with-a-control-character", lambda ws: ["run", str(ws.scenario(system=ws.file(
        "sys.yaml", 'base: "a\\e.yaml"\n')))], 2, ["sys.yaml", "base", "control character"]),
    ("yaml-key-with-terminal-escapes", lambda ws: ["run", str(ws.scenario(system=ws.file(
        "sys.yaml", 'components:\n  "\\e]0;pwned\\a": {fmu: x.fmu}\n')))], 2,
     ["sys.yaml", "\\x1b]0;pwned\\x07"]),
    ("system-value-with-terminal-escapes", lambda ws: ["run", str(ws.file(
        "s.yaml", 'system: "\\e]0;pwned\\a"\nstop_time: 1\n'))], 2,
     ["s.yaml", "system", "\\x1b]0;pwned\\x07", "control character"]),
    ("system-value-with-a-nul-byte", lambda ws: ["run", str(ws.file(
        "s.yaml", 'system: "sys\\0.yaml"\nstop_time: 1\n'))], 2,
     ["s.yaml", "system", "\\x00", "control character"]),
    ("yaml-5000-digit-integer", lambda ws: ["run", str(ws.file(
        "s.yaml", f"system: sys.yaml\nstop_time: {'9' * 5000}\n"))], 2,
     ["s.yaml", "line 2", "key 'stop_time'"]),
    ("yaml-impossible-timestamp", lambda ws: ["run", str(ws.file(
        "s.yaml", "system: sys.yaml\nstop_time: 1\ndescription: 2020-13-45\n"))], 2,
     ["s.yaml", "line 3", "key 'description'", "month"]),
    ("reproduce-od-99", lambda ws: _reproduce(ws)[:3] + ["--od", "99"], 2,
     ["--od 99", "thesis's ODs"]),
    ("reproduce-target-nosuch", lambda ws: _reproduce(ws)[:3] + ["--target", "nosuch"], 2,
     ["--target nosuch", "wooden_door"]),
    ("reproduce-out-a-file", lambda ws: ["reproduce", "--out", str(ws.file("afile", "x")),
                                         "--seeds", "1"], 2, ["--out", "is a file"]),
    ("export-out-a-file", lambda ws: ["export", "--scenario", str(LOOP), "--out",
                                      str(ws.file("afile", "x"))], 2,
     ["--out", "is a file"]),
    # --- 6. FMI 3 types ---------------------------------------------------------------------
    ("fmi3-enumeration-into-an-fmi2-enumeration", lambda ws: ["run", str(ws.scenario(
        system=ws.system({"a": "probe3", "p": "probe"}, ["a.e_out -> p.e_in"])))], 2,
     ["sys.yaml", "type mismatch", "64 bits"]),
    ("fmi3-float32-beyond-its-range", lambda ws: ["run", str(ws.scenario(system=ws.system(
        {"a": "probe3"}))), "--set", "a.f=1e39"], 2, ["--set a.f=1e39", "Float32"]),
    ("fmi3-enumeration-not-an-item", lambda ws: ["run", str(ws.scenario(system=ws.system(
        {"a": "probe3"}))), "--set", "a.e_param=3"], 2, ["a.e_param", "not one of the items"]),
]


def _ssp_twice(ws: Workspace) -> Path:
    path = _ssp_named(ws, "p", "probe")
    with zipfile.ZipFile(path) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    component = ssd[ssd.index("<ssd:Component"):ssd.index("</ssd:Elements>")]
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd.replace(component, component * 2))
        z.write(ws.fmus["probe"], "resources/Probe.fmu")
    return path


def _linked_out(ws: Workspace) -> Path:
    (ws.root / "real").mkdir()
    os.symlink(ws.root / "real", ws.root / "o")
    return ws.root / "o"


class _Holder:
    """Another process holding a folder's lock (a sweep or a reproduction running)."""

    def __init__(self, folder: Path) -> None:
        code = ("import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDONLY); "
                "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); sys.stdin.read()")
        self.proc = subprocess.Popen([sys.executable, "-c", code, str(folder)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "held"

    def release(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


_HOLDERS: list[_Holder] = []


def _held(ws: Workspace) -> Path:
    folder = ws.root / "sweep_out"
    (folder / "runs").mkdir(parents=True)
    _HOLDERS.append(_Holder(folder))
    return folder


def _reproduce_into_held(ws: Workspace) -> list[str]:
    """A run of the user's writing DIR/baselines while ``reproduce --out DIR`` starts."""
    run = ws.user_files("rep/baselines", "run.json", "results.csv")
    _HOLDERS.append(_Holder(run))
    return _reproduce(ws)


def _snapshot(root: Path) -> dict[str, tuple]:
    """Every file, folder and link under ``root`` (a folder's own mtime changes when a
    temporary folder comes and goes in it, so only its mode counts)."""
    out = {}
    for p in root.rglob("*"):
        st = p.lstat()
        out[str(p.relative_to(root))] = (st.st_mode,) if p.is_dir() and not p.is_symlink() \
            else (st.st_mode, st.st_size, st.st_mtime_ns,
                  os.readlink(p) if p.is_symlink() else None)
    return out


@pytest.fixture
def workspace(tmp_path, fmus, finished, monkeypatch) -> Workspace:
    private = tmp_path / "tmp"  # the master's temporary folders must all be gone afterwards
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    root = tmp_path / "ws"
    root.mkdir()
    monkeypatch.chdir(root)
    ws = Workspace(root, fmus, finished)
    ws.file("victim.txt", "victim\n")
    ws.file("home/.bashrc", "the user's own\n")
    yield ws
    while _HOLDERS:
        _HOLDERS.pop().release()


def test_the_table_covers_the_audit():
    assert len(CASES) >= 45 and len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case, build, code, needles", CASES, ids=[c[0] for c in CASES])
def test_hostile_input(case, build, code, needles, workspace, capsys, monkeypatch):
    import dask

    ws = workspace
    marker = ws.root.parent / "MARKER"
    monkeypatch.setenv("PROBE_MARKER", str(marker))  # the evil FMU's instantiate writes it
    argv = build(ws)
    before = _snapshot(ws.root.parent)
    capsys.readouterr()
    setting = {"distributed.comm.timeouts.connect": "abc"} if case.startswith("dask") else {}
    with dask.config.set(setting):
        assert main(argv) == code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err and captured.out == ""
    assert not any(ord(c) < 32 for c in err), repr(err)  # no raw terminal escape
    for needle in needles:
        assert needle in err, f"{needle!r} not in {err!r}"
    assert _snapshot(ws.root.parent) == before  # nothing created, changed or deleted
    assert not marker.exists()  # no FMU code ran


# --- what runs do now, measured: the values, the files ---------------------------------------
def _run(ws: Workspace, *args: str) -> int:
    return main(["run", *args])


def test_a_contracting_loop_settles_to_its_fixed_point_at_t0(workspace, capsys):
    """y = u/2 + 1 fed back into u: the fixed point 2, reached exactly (about 55 passes)."""
    ws = workspace
    sc = ws.scenario(system=ws.system(conns=["p.y -> p.u"]))
    assert _run(ws, str(sc), "--out", str(ws.root / "o")) == 0
    first = (ws.root / "o" / "results.csv").read_text().splitlines()[1].split(",")
    header = (ws.root / "o" / "results.csv").read_text().splitlines()[0].split(",")
    assert float(first[header.index("p.y")]) == 2.0


def test_a_loop_that_does_not_settle_still_fails_at_t0_naming_master(workspace, capsys):
    """y = -u + 1 fed back: it swings between 0 and 1 for ever, far outside the tolerance."""
    ws = workspace
    sc = ws.scenario("parameters: {p.a: -1.0}\n", system=ws.system(conns=["p.y -> p.u"]))
    assert _run(ws, str(sc), "--out", str(ws.root / "o")) == 2  # bad input: nothing written
    assert "initialization failed: master: the initial values did not settle" in \
        capsys.readouterr().err
    assert not (ws.root / "o").exists()


@pytest.mark.parametrize("comps, conns, code, said", [
    # unconnected: read first for the t0 row, so the run fails there (its folder says so)
    ({"p": "probe"}, [], 1, "(p at t=0 s: output y is nan)"),
    # connected: read in Initialization Mode, so the scenario is refused before any file
    ({"p": "probe", "q": "probe"}, ["p.y -> q.u"], 2, "initialization failed: p: output y is nan")])
def test_a_nan_at_t0_names_the_component_that_produced_it(workspace, capsys, comps, conns, code,
                                                         said):
    ws = workspace
    sc = ws.scenario("parameters: {p.mode: 1}\n", system=ws.system(comps, conns))
    assert _run(ws, str(sc), "--out", str(ws.root / "o")) == code
    err = capsys.readouterr().err
    assert said in err.replace("t=0.0", "t=0") and "loop" not in err


def test_fmi3_enumerations_strings_and_float32_round_trip_through_a_checkpoint(workspace):
    """Int64 Enumerations (2^40 + 5) between FMI 3 FMUs, Float32 and String outputs: in
    results.csv, in the checkpoint, and through resume byte for byte."""
    ws = workspace
    label = 'a, "quoted"\nline'
    sc = ws.file("s.yaml", json.dumps({
        "system": str(ws.system({"a": "probe3", "b": "probe3"}, ["a.e_out -> b.e_in"])),
        "stop_time": 2.0, "step": 0.1, "parameters": {"a.f": 3.0e38, "a.label": label}}))
    out = ws.root / "o"
    assert _run(ws, str(sc), "--out", str(out), "--checkpoint-every", "1") == 0
    whole = (out / "results.csv").read_bytes()
    import csv
    import io

    rows = list(csv.DictReader(io.StringIO(whole.decode())))
    assert rows[-1]["b.e_echo"] == str(BIG) and rows[-1]["a.s"] == label
    assert float(rows[-1]["a.f_out"]) == float(__import__("numpy").float32(3.0e38))
    doc = json.loads((out / "checkpoint.json").read_text())
    assert doc["outputs"]["b"]["e_echo"] == BIG and doc["outputs"]["a"]["s"].endswith("line")
    assert main(["resume", str(out)]) == 0
    assert (out / "results.csv").read_bytes() == whole


def test_an_export_never_holds_two_files_of_one_name(workspace):
    """An FMI 2 and an FMI 3 Carrier.fmu: two members, two files, and the SSP still loads."""
    ws = workspace
    ours()
    build = REPO / "build"
    sysf = ws.file("sys.yaml", f"components:\n  c2: {{fmu: {build}/fmus/Carrier.fmu}}\n"
                               f"  c3: {{fmu: {ours3()['Carrier']}}}\n")
    assert main(["export", "--scenario", str(ws.scenario(system=sysf)), "--out",
                 str(ws.root / "e")]) == 0
    names = zipfile.ZipFile(ws.root / "e" / "lidar_esc.ssp").namelist()
    assert len(names) == len(set(names))
    assert {"resources/Carrier.fmu", "resources/Carrier_c3.fmu"} <= set(names)
    assert {"Carrier.fmu", "Carrier_c3.fmu", "export.json"} <= {p.name for p in
                                                                (ws.root / "e").iterdir()}
    from cosim.scenario import load_ssp_scenario

    scenario = load_ssp_scenario(ws.root / "e" / "lidar_esc.ssp")
    assert {c.model.fmiVersion for c in scenario.system.components.values()} == {"2.0", "3.0"}


def test_overwrite_removes_only_what_the_earlier_run_listed(workspace):
    ws = workspace
    out = ws.root / "o"
    assert _run(ws, str(ws.scenario()), "--out", str(out)) == 0
    listed = json.loads((out / "run.json").read_text())["files"]
    assert set(listed) == {"run.json", "results.csv", "summary.json"}  # what it created
    ws.file("o/notes.txt", "mine\n")
    assert _run(ws, str(ws.scenario(stop=0.5)), "--out", str(out), "--overwrite") == 0
    assert (out / "notes.txt").read_text() == "mine\n"
    assert len((out / "results.csv").read_text().splitlines()) == 1 + 6


def test_export_over_its_own_folder_needs_overwrite_and_keeps_other_files(workspace, capsys):
    ws = workspace
    out = ws.root / "e"
    argv = ["export", "--out", str(out), "--scenario", str(REPO / "scenarios/default.yaml")]
    assert main(argv) == 0
    ws.file("e/notes.txt", "mine\n")
    assert main(argv) == 2 and "--overwrite" in capsys.readouterr().err
    assert main([*argv, "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine\n"
    listed = json.loads((out / "export.json").read_text())["files"]
    assert "notes.txt" not in listed and "lidar_esc.ssp" in listed
    assert not (out / ".owner").exists()  # the private build folder's, not the export's


def test_an_interrupted_export_leaves_no_partial_folder(workspace, monkeypatch, capsys):
    """SIGTERM ends a command as Ctrl-C does; the export removes what it wrote."""
    ws = workspace
    from lidar_esc import export as export_module

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends

    monkeypatch.setattr(export_module, "write_ssp", terminated)
    assert main(["export", "--out", str(ws.root / "e"), "--scenario",
                 str(REPO / "scenarios/default.yaml")]) == 130
    assert capsys.readouterr().err.strip() == "lidar-esc: interrupted"
    assert not (ws.root / "e").exists()


def test_sigterm_during_start_up_exits_130_with_one_line(tmp_path):
    """The console script's first statement handles SIGTERM, as it does SIGINT."""
    code = ("import os, signal, lidar_esc._entry; os.kill(os.getpid(), signal.SIGTERM); "
            "import time; time.sleep(10)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 130 and proc.stderr.strip() == "lidar-esc: interrupted"


def test_out_of_memory_fails_the_run_as_master_and_the_summary_says_so(workspace, monkeypatch,
                                                                      capsys):
    ws = workspace
    from cosim import observers

    real = observers.CSVWriter.row

    def row(self, values):
        if self._n == 5:
            raise MemoryError
        real(self, values)

    monkeypatch.setattr(observers.CSVWriter, "row", row)
    assert _run(ws, str(ws.scenario()), "--out", str(ws.root / "o")) == 1
    assert "master" in capsys.readouterr().err
    summary = json.loads((ws.root / "o" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failure"]["component"] == "master"
    assert summary["failure"]["reason"].startswith("out of memory")


def test_kept_messages_and_fmu_log_are_bounded(workspace, monkeypatch):
    """One 10 kB error-status message per step: the instance keeps the last
    ``MESSAGES_KEPT``, cut; fmu.log stops at its limit and says how many it left out."""
    import tracemalloc

    from cosim import run as run_module

    ws = workspace
    monkeypatch.setattr(run_module, "MAX_LOG_BYTES", 200_000)
    sc = ws.scenario("parameters: {p.mode: 2}\n", stop=400.0)
    tracemalloc.start()
    try:
        assert _run(ws, str(sc), "--out", str(ws.root / "o")) == 0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8e6, peak  # 4000 messages of ~2 kB (FMPy's formatter cuts them) kept: 8 MB
    log = (ws.root / "o" / "fmu.log").read_text()
    assert len(log) < 210_000 and "further messages are not in it" in log.splitlines()[-1]


def test_the_collector_keeps_8_bytes_a_value():
    import tracemalloc

    from cosim.observers import Collector

    c = Collector()
    c.start([f"p{i}.y" for i in range(200)], 10_000)
    row = [0.5] * 201
    tracemalloc.start()
    for _ in range(10_000):
        c.row(row)
    size, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert size / 10_000 < 201 * 8 * 1.5  # 8 kB a row as Python lists of floats
    assert len(c) == 10_000 and c.arrays()["p199.y"][-1] == 0.5


def test_a_restored_carrier_state_is_range_checked():
    """A sub-step of 1e-15 s (10^14 sub-steps a step) is refused when the state is read."""
    sys.path.insert(0, str(REPO / "fmus"))
    try:
        from fmus.lidar_esc_fmi import decode_state, encode_state
    finally:
        sys.path.remove(str(REPO / "fmus"))
    from models.carrier import OmniCarrier

    doc = json.loads(json.dumps(encode_state(OmniCarrier())).replace(
        '"substep_s": 0.01', '"substep_s": 1e-15'))
    with pytest.raises(ValueError, match="substep_s"):
        decode_state(doc, "models")
    assert decode_state(encode_state(OmniCarrier()), "models").params.substep_s == 0.01


def test_stale_temporary_folders_go_only_with_our_owner_file(tmp_path):
    from cosim import tempdirs

    old = time.time() - 7200
    keep = {}
    for name, owner in (("cosim_my_thesis_data", None), ("cosim_notes", b"notes\n"),
                        ("cosim_run_dead", tempdirs.OWNER_MARK + b"pid 1\n")):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "data.txt").write_text("precious")
        if owner is not None:
            (folder / tempdirs.OWNER).write_bytes(owner)
        os.utime(folder, (old, old))
        keep[name] = folder
    os.symlink(keep["cosim_run_dead"], tmp_path / "cosim_link")
    assert tempdirs.sweep_stale(str(tmp_path)) == [keep["cosim_run_dead"]]
    assert (keep["cosim_my_thesis_data"] / "data.txt").exists()
    assert (keep["cosim_notes"] / "data.txt").exists()


def test_the_checkpoint_key_is_this_accounts_alone(tmp_path, monkeypatch, capsys, finished):
    """A key others can read is refused; with another account's key a checkpoint is refused
    as not sealed by this one."""
    from cosim import seal

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "other"))
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    (run / "summary.json").write_text('{"status": "running"}')  # as a killed run leaves it
    assert main(["resume", str(run)]) == 2
    assert "seal" in capsys.readouterr().err
    seal.key_path().chmod(0o644)
    assert main(["resume", str(run)]) == 2
    assert "only you can read" in capsys.readouterr().err


# --- sweeps: TLS, a misbehaving peer, own folders --------------------------------------------
def _certificates(tmp: Path) -> dict[str, str]:
    def openssl(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True)

    if shutil.which("openssl") is None:
        pytest.skip("no openssl to make the test's certificates")
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    openssl("req", "-x509", *ec, "-keyout", str(tmp / "ca.key"), "-out", str(tmp / "ca.pem"),
            "-days", "2", "-subj", "/CN=lidar-esc tests CA")
    openssl("req", *ec, "-keyout", str(tmp / "peer.key"), "-out", str(tmp / "peer.csr"),
            "-subj", "/CN=peer")
    openssl("x509", "-req", "-in", str(tmp / "peer.csr"), "-CA", str(tmp / "ca.pem"),
            "-CAkey", str(tmp / "ca.key"), "-CAcreateserial", "-out", str(tmp / "peer.pem"),
            "-days", "2")
    return {"ca": str(tmp / "ca.pem"), "cert": str(tmp / "peer.pem"),
            "key": str(tmp / "peer.key")}


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    """A TLS scheduler with one worker thread, in this process (the tests' C FMUs run in
    threads), with certificates signed by a CA made for the test."""
    import logging

    from distributed import LocalCluster
    from distributed.security import Security

    pem = _certificates(tmp_path_factory.mktemp("tls"))
    roles = {f"tls_{role}_{part}": pem[part] for role in ("scheduler", "worker", "client")
             for part in ("cert", "key")}
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                           protocol="tls://", dashboard_address=None,
                           silence_logs=logging.CRITICAL,
                           security=Security(tls_ca_file=pem["ca"], require_encryption=True,
                                             **roles))
    yield cluster.scheduler_address, pem
    cluster.close()


@pytest.mark.filterwarnings("ignore:Port .* is already in use")
def test_a_sweep_on_a_tls_scheduler_resumes_and_overwrites_only_its_own(workspace, tls_cluster,
                                                                        capsys):
    address, pem = tls_cluster
    ws = workspace
    out = ws.root / "o"
    tls = ["--scheduler", address, "--tls-ca-file", pem["ca"], "--tls-cert", pem["cert"],
           "--tls-key", pem["key"], "--quiet", "--no-plot"]
    argv = ["sweep", str(ws.sweep()), "--out", str(out), *tls]
    assert main(argv) == 0
    assert "plain-TCP" not in capsys.readouterr().err
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2 and all((r / "run.json").exists() for r in runs)
    ws.file("o/notes.txt", "mine\n")
    ws.file(f"o/runs/{runs[0].name}/notes.txt", "mine too\n")
    stamp = (runs[1] / "results.csv").stat().st_mtime_ns
    assert main(argv) == 0  # resumes: both complete, nothing runs again
    assert (runs[1] / "results.csv").stat().st_mtime_ns == stamp
    assert main([*argv, "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine\n"
    assert (runs[0] / "notes.txt").read_text() == "mine too\n"
    assert (runs[1] / "results.csv").stat().st_mtime_ns != stamp  # run again
    wrong = ["sweep", str(ws.sweep()), "--out", str(ws.root / "o2"), "--scheduler", address,
             "--tls-ca-file", pem["cert"], "--tls-cert", pem["cert"], "--tls-key", pem["key"]]
    capsys.readouterr()
    assert main(wrong) == 2  # the scheduler's certificate is not signed by that "CA"
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler" in err


class _Peer:
    """A TCP server that is no Dask scheduler: it sends ``reply`` (garbage) or nothing."""

    def __init__(self, reply: bytes | None) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        with contextlib.suppress(OSError):
            while True:
                conn, _ = self.sock.accept()
                self.conns.append(conn)
                if self.reply is not None:
                    conn.sendall(self.reply)

    def close(self) -> None:
        for c in [*self.conns, self.sock]:
            c.close()


@pytest.mark.parametrize("reply, needle", [
    (bytes(range(256)) * 64, "not a Dask scheduler"),
    ((1).to_bytes(8, "little") + (2**62).to_bytes(8, "little") + b"x" * 64,
     "not a Dask scheduler"),
    (None, "no Dask scheduler answered")], ids=["garbage", "a-huge-frame", "silent"])
def test_a_peer_that_is_no_scheduler_is_one_line(workspace, capsys, monkeypatch, reply, needle):
    from cosim.sweep import scheduler

    monkeypatch.setattr(scheduler, "CONNECT_S", 1.0)
    peer = _Peer(reply)
    try:
        assert main(["sweep", str(workspace.sweep()), "--out", str(workspace.root / "o"),
                     "--scheduler", peer.address, "--trust-scheduler", "--quiet"]) == 2
    finally:
        peer.close()
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err, err


def test_reproduce_resumes_its_own_folder_and_overwrite_removes_only_its_files(tmp_path):
    """The manifest decides: the same code resumes, other code needs --overwrite, which
    removes the sweeps' and the report's own files and nothing else."""
    from cosim.errors import ConfigError
    from cosim.outdir import mark_run
    from cosim.safefs import Folder
    from cosim.sweep import folder as sweep_folder
    from lidar_esc.reproduce import folder as rfolder

    out = tmp_path / "rep"
    run = out / "experiment1" / "runs" / "r1"
    run.mkdir(parents=True)
    with Folder.open(run) as f:
        mark_run(f, {"sweep_run": "r1"})
    (run / "results.csv").write_text("time\n0\n")
    (run / "mine.txt").write_text("mine\n")
    with Folder.open(out / "experiment1") as f:
        sweep_folder.mark(f, {"runs": []}, ["summary.csv"])
    (out / "experiment1" / "summary.csv").write_text("x\n")
    (out / "report.md").write_text("# report\n")
    (out / "notes.md").write_text("mine\n")
    made_by = rfolder.fingerprint()
    with Folder.open(out) as f:
        rfolder.mark(f, made_by, ["experiment1"], ["report.md"], complete=True)
        assert rfolder.claim(f, False, made_by)["experiments"] == ["experiment1"]
        with pytest.raises(ConfigError, match="other code"):
            rfolder.claim(f, False, {**made_by, "code": "0" * 64})
        assert rfolder.claim(f, True, {**made_by, "code": "0" * 64}) == {}
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert left == ["experiment1", "experiment1/runs", "experiment1/runs/r1",
                    "experiment1/runs/r1/mine.txt", "notes.md"]

# --- python: components: a resume imports no module the original run did not ----------------
def _python_run(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A run whose pid is a python: class in a file of its own, with checkpoints; its folder
    left as a run killed after its last checkpoint leaves it."""
    ours()
    module = tmp_path / "comp.py"
    module.write_text("from fmus.lidar_esc_pid import SpeedController\n\n\n"
                      "class Pid(SpeedController):\n    pass\n")
    out = tmp_path / "run"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "2",
                 "--checkpoint-every", "1", "--swap", f"pid=python:{module}:Pid",
                 "--out", str(out)]) == 0
    (out / "summary.json").write_text('{"status": "running"}')
    return module, out, tmp_path / "MARKER"


def test_resume_refuses_an_edited_python_component_before_importing_it(tmp_path, capsys):
    module, out, marker = _python_run(tmp_path)
    module.write_text(module.read_text() + f"\nopen({str(marker)!r}, 'w').close()\n")
    sys.modules.pop(next((n for n in sys.modules if n.startswith("cosim_component_")), ""),
                    None)  # as a new process would import it
    capsys.readouterr()
    assert main(["resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "checkpoint.json" in err and "python: source files changed" in err
    assert len(err.strip().splitlines()) == 1 and not marker.exists()


def test_resume_refuses_a_run_json_that_swaps_in_other_code(tmp_path, capsys):
    module, out, marker = _python_run(tmp_path)
    evil = tmp_path / "evil.py"
    evil.write_text(f"open({str(marker)!r}, 'w').close()\n" + module.read_text())
    doc = json.loads((out / "run.json").read_text())
    doc["swaps"] = {"pid": f"python:{evil}:Pid"}
    (out / "run.json").write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'swaps' differs" in err and "sealed" in err and not marker.exists()


def test_info_escapes_what_an_fmu_says(workspace, capsys):
    """An FMU's own text (a right-to-left override in a variable's name) is printed escaped."""
    ws = workspace
    src = ws.fmus["probe"]
    with zipfile.ZipFile(src) as z:
        md = z.read("modelDescription.xml").decode()
    fmu = _zip_edit(src, ws.root / "rtl.fmu", drop=lambda n: n == "modelDescription.xml",
                    extra={"modelDescription.xml": md.replace(
                        'name="a"', 'name="\u202ea"').encode()})
    assert main(["info", str(fmu)]) == 0
    out = capsys.readouterr().out
    assert "\u202e" not in out and "\\u202e" in out
