"""Hostile input, table-driven: every case exits with its code and one line naming the file and
the key, shows no traceback, and changes nothing outside the run's folder (the temporary
folders included). The resume cases also leave the run's folder itself untouched."""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from lidar_esc.cli import main

from .fmu_helpers import REPO, as_if_killed, ours
from .processes import PATIENCE, default_sigint, rows_written, stop_at, wait_stopped, wait_until

LOOP = REPO / "scenarios" / "systems" / "loop.yaml"
SSD_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


@dataclass
class Workspace:
    root: Path
    fmus: dict[str, Path]
    checkpointed: Path  # a finished run of 25 s with checkpoints, to copy and tamper with

    def file(self, name: str, text: str | bytes) -> Path:
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return path

    def scenario(self, extra: str = "", system: str | None = None, name: str = "s.yaml",
                 stop: str = "2.0") -> Path:
        system = system or str(LOOP)
        return self.file(name, f"system: {system}\nstop_time: {stop}\nstep: 0.1\n{extra}")

    def system(self, body: str, name: str = "sys.yaml") -> Path:
        return self.file(name, body)

    def fmu_copy(self, name: str, edit) -> Path:
        """A copy of one of our FMUs with ``edit(member name, bytes) -> (name, bytes)``
        applied to every member (None drops it), and extra members from ``edit.extra``."""
        src, dst = self.fmus[name], self.root / f"{name}_edited.fmu"
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
            for item in zin.infolist():
                kept = edit(item.filename, zin.read(item))
                if kept:
                    zout.writestr(kept[0], kept[1])
            for member, data in getattr(edit, "extra", {}).items():
                zout.writestr(member, data)
        return dst

    def one_component_system(self, fmu: Path, name: str = "one.yaml") -> Path:
        return self.system(f"components:\n  carrier: {{fmu: {fmu}}}\n", name)

    def ssp(self, source: str = "resources/Carrier.fmu", value: str = "2.0",
            system: bool = True, doctype: str = "", name: str = "s.ssp",
            with_source: bool = True) -> Path:
        src = f' source="{source}"' if with_source else ""
        component = (f'<ssd:Elements><ssd:Component name="carrier" '
                     f'type="application/x-fmu-sharedlibrary"{src}><ssd:ParameterBindings>'
                     f'<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet '
                     f'version="1.0" name="carrier"><ssv:Parameters><ssv:Parameter name="x0">'
                     f'<ssv:Real value="{value}"/></ssv:Parameter></ssv:Parameters>'
                     f'</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
                     f'</ssd:ParameterBindings></ssd:Component></ssd:Elements>')
        body = f'<ssd:System name="loop">{component}</ssd:System>' if system else ""
        ssd = (f'<?xml version="1.0" encoding="UTF-8"?>{doctype}<ssd:SystemStructureDescription '
               f'{SSD_NS} version="1.0" name="s">{body}<ssd:DefaultExperiment startTime="0.0" '
               f'stopTime="2.0"/></ssd:SystemStructureDescription>')
        path = self.root / name
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("SystemStructure.ssd", ssd)
            z.write(self.fmus["Carrier"], "resources/Carrier.fmu")
        return path

    def tampered_run(self, change) -> Path:
        """A copy of the checkpointed run with ``change(folder)`` applied."""
        run = self.root / "tampered"
        shutil.copytree(self.checkpointed, run)
        change(run)
        return run


def _resealed(doc: dict) -> str:
    """A checkpoint edited as a careful forger would: its body digest recomputed, so that the
    check under test, not the digest, is what refuses it."""
    from cosim.checkpoint import body_digest

    doc["sha256"] = body_digest(doc)
    return json.dumps(doc)


def _edit_json(name: str, reseal: bool = True, **fields):
    def change(run: Path) -> None:
        doc = json.loads((run / name).read_text())
        doc.update(fields)
        (run / name).write_text(_resealed(doc) if reseal and name == "checkpoint.json"
                                else json.dumps(doc))
    return change


def _edit_checkpoint(**fields):
    return _edit_json("checkpoint.json", **fields)


def _edit_doc(key: str, fn, reseal: bool = True):
    def change(run: Path) -> None:
        doc = json.loads((run / "checkpoint.json").read_text())
        fn(doc[key])
        (run / "checkpoint.json").write_text(_resealed(doc) if reseal else json.dumps(doc))
    return change


def _state_x(states: dict) -> None:
    """carrier's model state with x = 100 m (a plausible number, base64 JSON inside)."""
    state = json.loads(base64.b64decode(states["carrier"]))
    text = json.dumps(state)
    assert '"x": ' in text
    states["carrier"] = base64.b64encode(text.replace('"x": ', '"x": 100.0, "x_": ', 1)
                                         .encode()).decode()


def _write(name: str, data: bytes):
    return lambda run: (run / name).write_bytes(data)


def _edit_run_json(**fields):
    return _edit_json("run.json", **fields)


def _cut_results(run: Path) -> None:
    lines = (run / "results.csv").read_bytes().splitlines(keepends=True)
    (run / "results.csv").write_bytes(b"".join(lines[:50]) + lines[50][:7])


def _change_a_row(run: Path) -> None:
    data = (run / "results.csv").read_bytes().splitlines(keepends=True)
    data[10] = data[10].replace(b"1", b"2", 1)
    (run / "results.csv").write_bytes(b"".join(data))


def _alias_bomb() -> str:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, "
              f"*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 9)]
    return "\n".join(lines) + "\ndescription: *a8\n"


def _with(member: str, data: bytes):
    def edit(name, content):
        return (name, content)
    edit.extra = {member: data}
    return edit


def _md_edit(fn):
    def edit(name, content):
        return (name, fn(content.decode()).encode()) if name == "modelDescription.xml" \
            else (name, content)
    return edit


def _symlinked(ws: Workspace) -> Path:
    path = ws.root / "symlink.fmu"
    shutil.copy(ws.fmus["Carrier"], path)
    with zipfile.ZipFile(path, "a") as z:
        info = zipfile.ZipInfo("resources/link")
        info.external_attr = (0o120777 << 16)  # a symbolic link to /etc
        z.writestr(info, "/etc")
    return path


def _bomb(ws: Workspace) -> Path:
    path = ws.root / "bomb.fmu"
    shutil.copy(ws.fmus["Carrier"], path)
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as z, \
            z.open("resources/zeros.bin", "w", force_zip64=True) as fh:
        for _ in range(64):
            fh.write(bytes(1 << 20))
    return path


XXE = ('<!DOCTYPE fmiModelDescription [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>')
BIG = 11 * 1024 * 1024

# (id, build(ws) -> argv, exit code, substrings the one line must hold)
CASES = [
    # --- scenario files -------------------------------------------------------------------
    ("scenario-missing", lambda ws: ["run", str(ws.root / "nope.yaml")], 2,
     ["nope.yaml", "not found"]),
    ("scenario-not-utf8", lambda ws: ["run", str(ws.file("s.yaml", b"stop_time: \xff\xfe"))],
     2, ["s.yaml", "not UTF-8"]),
    ("scenario-too-large", lambda ws: ["run", str(ws.file("s.yaml", b"#" * BIG))], 2,
     ["s.yaml", "larger than 10 MB"]),
    ("scenario-alias-bomb", lambda ws: ["run", str(ws.scenario(_alias_bomb()))], 2,
     ["s.yaml", "alias"]),
    ("scenario-duplicate-key", lambda ws: ["run", str(ws.scenario("stop_time: 3.0\n"))], 2,
     ["s.yaml", "stop_time", "line 2", "line 4"]),
    ("scenario-python-tag", lambda ws: ["run", str(ws.scenario(
        "description: !!python/object/apply:os.system [touch PWNED]\n"))], 2,
     ["s.yaml", "python/object"]),
    ("scenario-typo-key", lambda ws: ["run", str(ws.scenario("stop_tme: 3\n"))], 2,
     ["s.yaml", "stop_tme", "stop_time"]),
    ("scenario-nan-stop", lambda ws: ["run", str(ws.scenario(stop=".nan"))], 2,
     ["s.yaml", "stop_time", "finite"]),
    ("scenario-step-longer-than-run", lambda ws: ["run", str(ws.file(
        "s.yaml", f"system: {LOOP}\nstop_time: 0.5\nstep: 1.0\n"))], 2, ["s.yaml", "step"]),
    ("scenario-not-whole-steps", lambda ws: ["run", str(ws.scenario(stop="1.95"))], 2,
     ["s.yaml", "stop_time", "whole number of steps"]),
    ("scenario-slow-step-past-stop", lambda ws: ["run", str(ws.scenario(
        "steps: {ei: 0.2}\n", stop="8.5"))], 2, ["s.yaml", "steps.ei", "stop_time 8.4 or 8.6"]),
    ("scenario-huge-seed", lambda ws: ["run", str(ws.scenario(f"seed: {2**70}\n"))], 2,
     ["s.yaml", "seed", "2^32"]),
    ("scenario-list-parameters", lambda ws: ["run", str(ws.scenario(
        "parameters: [sensor.od, 1]\n"))], 2, ["s.yaml", "parameters"]),
    ("scenario-nan-parameter", lambda ws: ["run", str(ws.scenario(
        "parameters: {sensor.od: .nan}\n"))], 2, ["s.yaml", "sensor.od", "finite"]),
    ("scenario-nan-event", lambda ws: ["run", str(ws.scenario(
        "events: [{t: 1.0, set: {sensor.od: .nan}}]\n"))], 2, ["s.yaml", "sensor.od", "finite"]),
    ("scenario-unknown-variable", lambda ws: ["run", str(ws.scenario(
        "parameters: {sensor.odd: 1.0}\n"))], 2, ["s.yaml", "odd", "od"]),
    ("scenario-yaml-1.2-float-ok-but-negative-step", lambda ws: ["run", str(ws.file(
        "s.yaml", f"system: {LOOP}\nstop_time: 1.0\nstep: -1e-1\n"))], 2, ["s.yaml", "step"]),
    # --- the command line -----------------------------------------------------------------
    ("cli-seed-2^32+1", lambda ws: ["run", str(ws.scenario()), "--seed", str(2**32 + 1)], 2,
     ["seed", "2^32"]),
    ("cli-negative-seed", lambda ws: ["run", str(ws.scenario()), "--seed", "-1"], 2,
     ["seed", "2^32"]),
    ("cli-stop-time-inf", lambda ws: ["run", str(ws.scenario()), "--stop-time", "inf"], 2,
     ["--stop-time", "finite"]),
    ("cli-stop-time-nan", lambda ws: ["run", str(ws.scenario()), "--stop-time", "nan"], 2,
     ["--stop-time", "finite"]),
    ("cli-checkpoint-every-inf", lambda ws: ["run", str(ws.scenario()), "--checkpoint-every",
                                             "inf"], 2, ["--checkpoint-every"]),
    ("cli-set-nan", lambda ws: ["run", str(ws.scenario()), "--set", "sensor.od=nan"], 2,
     ["--set sensor.od=nan", "finite"]),
    ("cli-set-typo", lambda ws: ["run", str(ws.scenario()), "--set", "sensr.od=1"], 2,
     ["--set", "sensr", "sensor"]),
    ("cli-unknown-option", lambda ws: ["run", str(ws.scenario()), "--stoptime", "3"], 2,
     ["--stoptime", "--help"]),
    ("cli-out-is-a-file", lambda ws: ["run", str(ws.scenario()), "--out",
                                      str(ws.file("afile", "x"))], 2, ["--out", "is a file"]),
    ("cli-out-under-a-file", lambda ws: ["run", str(ws.scenario()), "--out",
                                         str(ws.file("afile", "x") / "sub")], 2,
     ["--out", "is a file"]),
    # --- system files ---------------------------------------------------------------------
    ("system-dev-zero", lambda ws: ["run", str(ws.scenario(system="/dev/zero"))], 2,
     ["/dev/zero", "not a regular file"]),
    ("system-foreign-file-not-echoed", lambda ws: ["run", str(ws.scenario(system=str(ws.file(
        "shadow", "root:$6$SECRETHASH:19000:0:99999:7:::\n"))))], 2, ["shadow", "right file"]),
    ("system-order-nested-list", lambda ws: ["run", str(ws.scenario(system=str(ws.system(
        LOOP.read_text().replace("../../build", str(REPO / "build")).replace(
            "../contracts", str(REPO / "scenarios" / "contracts")) + "order: [[x]]\n"))))],
     2, ["sys.yaml", "order"]),
    ("system-list-parameters", lambda ws: ["run", str(ws.scenario(system=str(ws.system(
        f"components:\n  carrier: {{fmu: {ws.fmus['Carrier']}, parameters: [1, 2]}}\n"))))],
     2, ["sys.yaml", "parameters"]),
    ("system-bad-connection", lambda ws: ["run", str(ws.scenario(system=str(ws.system(
        LOOP.read_text().replace("../../build", str(REPO / "build")).replace(
            "../contracts", str(REPO / "scenarios" / "contracts"))
        .replace("carrier.x -> sensor.x", "carrier.xx -> sensor.x")))))], 2,
     ["sys.yaml", "xx"]),
    # --- FMU archives ---------------------------------------------------------------------
    ("fmu-missing", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.root / "gone.fmu"))))], 2, ["one.yaml", "gone.fmu"]),
    ("fmu-not-a-zip", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.file("text.fmu", "hello")))))], 2, ["text.fmu", "not a zip"]),
    ("fmu-zip-slip", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.fmu_copy("Carrier", _with("../escape.txt", b"x"))))))], 2,
     ["Carrier_edited.fmu", "'..'"]),
    ("fmu-backslash", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.fmu_copy("Carrier", _with("resources\\evil.txt", b"x"))))))], 2,
     ["Carrier_edited.fmu", "backslash"]),
    ("fmu-absolute-name", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.fmu_copy("Carrier", _with("/tmp/evil.txt", b"x"))))))], 2,
     ["Carrier_edited.fmu", "absolute"]),
    ("fmu-symlink", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        _symlinked(ws)))))], 2, ["symlink.fmu", "link"]),
    ("fmu-zip-bomb", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        _bomb(ws)))))], 2, ["bomb.fmu", "zip bomb"]),
    ("fmu-xxe", lambda ws: ["run", str(ws.scenario(system=str(ws.one_component_system(
        ws.fmu_copy("Carrier", _md_edit(lambda md: md.replace("?>", "?>" + XXE, 1)))))))], 2,
     ["Carrier_edited.fmu", "modelDescription.xml"]),
    ("fmu-out-of-declared-range", lambda ws: ["run", str(ws.scenario(
        "parameters: {carrier.x0: -50.0}\n", system=str(ws.one_component_system(
            ws.fmu_copy("Carrier", _md_edit(lambda md: md.replace(
                '<Real start="7" unit="m"/>', '<Real start="7" unit="m" min="0" max="20"/>',
                1)))))))], 2,
     ["s.yaml", "carrier.x0", "declared range"]),
    # --- SSP archives ---------------------------------------------------------------------
    ("ssp-source-outside", lambda ws: ["run", str(ws.ssp(source="../../../etc/x.fmu"))], 2,
     ["s.ssp", "carrier", "outside"]),
    ("ssp-source-absolute", lambda ws: ["run", str(ws.ssp(source=str(ws.fmus["Carrier"])))],
     2, ["s.ssp", "carrier", "inside the archive"]),
    ("ssp-source-uri", lambda ws: ["run", str(ws.ssp(source="http://x/Carrier.fmu"))], 2,
     ["s.ssp", "carrier"]),
    ("ssp-no-source", lambda ws: ["run", str(ws.ssp(with_source=False))], 2,
     ["s.ssp", "source"]),
    ("ssp-no-system", lambda ws: ["run", str(ws.ssp(system=False))], 2, ["s.ssp", "System"]),
    ("ssp-xxe", lambda ws: ["run", str(ws.ssp(doctype=XXE.replace(
        "fmiModelDescription", "ssd:SystemStructureDescription")))], 2,
     ["s.ssp", "SystemStructure.ssd"]),
    ("ssp-bad-value", lambda ws: ["run", str(ws.ssp(value="abc"))], 2,
     ["s.ssp", "carrier", "x0", "abc"]),
    ("ssp-nan-value", lambda ws: ["run", str(ws.ssp(value="NaN"))], 2,
     ["s.ssp", "carrier", "x0", "finite"]),
    # --- sweeps ---------------------------------------------------------------------------
    ("sweep-nan-stop", lambda ws: ["sweep", str(ws.file("sw.yaml", f"base: {ws.scenario()}\n"
                                                        "stop_time: .nan\n"
                                                        "grid: {sensor.od: [0.0, 0.6]}\n")),
                                   "--out", str(ws.root / "out")], 2,
     ["sw.yaml", "stop_time", "finite"]),
    ("sweep-no-runs", lambda ws: ["sweep", str(ws.file("sw.yaml", f"base: {ws.scenario()}\n"
                                                       "grid: {sensor.od: []}\n")),
                                  "--out", str(ws.root / "out")], 2, ["sw.yaml", "non-empty"]),
    # --- output folders and checkpoints ---------------------------------------------------
    ("out-holds-an-earlier-run", lambda ws: ["run", str(ws.scenario()), "--out",
                                             str(ws.tampered_run(lambda run: None))], 2,
     ["--out", "earlier run", "--overwrite"]),
    ("resume-truncated-checkpoint", lambda ws: ["resume", str(ws.tampered_run(lambda run: (
        run / "checkpoint.json").write_bytes((run / "checkpoint.json").read_bytes()[:500])))],
     2, ["checkpoint.json", "not a readable checkpoint"]),
    ("resume-non-utf8-checkpoint", lambda ws: ["resume", str(ws.tampered_run(
        _write("checkpoint.json", b"\xff\xfe{}")))], 2, ["checkpoint.json", "UTF-8"]),
    ("resume-checkpoint-not-object", lambda ws: ["resume", str(ws.tampered_run(
        _write("checkpoint.json", b"[1, 2]")))], 2, ["checkpoint.json", "JSON object"]),
    ("resume-k-next-huge", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(k_next=10**9)))], 2, ["checkpoint.json", "k_next"]),
    ("resume-k-next-float", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(k_next=100.0)))], 2, ["checkpoint.json", "k_next", "integer"]),
    ("resume-rows-mismatch", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(rows=5)))], 2, ["checkpoint.json", "rows"]),
    ("resume-old-format", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(format=None)))], 2, ["checkpoint.json", "format"]),
    ("resume-event-index", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(manipulators=[7])))], 2, ["checkpoint.json", "event index"]),
    ("resume-output-name", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "outputs", lambda o: o["sensor"].update(bogus=1.0))))], 2,
     ["checkpoint.json", "outputs.sensor"]),
    ("resume-output-nan", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "outputs", lambda o: o["carrier"].update(x=float("nan")))))], 2,
     ["checkpoint.json", "outputs.carrier.x"]),
    ("resume-state-not-base64", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "fmu_states", lambda s: s.update(esc="%%%"))))], 2, ["checkpoint.json", "esc", "base64"]),
    ("resume-state-garbage", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "fmu_states", lambda s: s.update(esc=base64.b64encode(b"\x00junk").decode()))))], 2,
     ["checkpoint.json", "component esc refused its saved state"]),
    ("resume-fmu-changed", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "fingerprint", lambda f: f["fmus"].update(esc="0" * 64))))], 2,
     ["checkpoint.json", "esc's FMU", "changed"]),
    ("resume-scenario-changed", lambda ws: ["resume", str(ws.tampered_run(_edit_doc(
        "fingerprint", lambda f: f.update(scenario="0" * 64))))], 2,
     ["checkpoint.json", "scenario file", "changed"]),
    ("resume-results-cut", lambda ws: ["resume", str(ws.tampered_run(_cut_results))], 2,
     ["checkpoint.json", "results.csv", "whole rows"]),
    ("resume-results-edited", lambda ws: ["resume", str(ws.tampered_run(_change_a_row))], 2,
     ["checkpoint.json", "results.csv", "differ"]),
    ("resume-run-json-types", lambda ws: ["resume", str(ws.tampered_run(
        _edit_run_json(seed="1; rm -rf /")))], 2, ["run.json", "seed", "type"]),
    ("resume-run-json-garbage", lambda ws: ["resume", str(ws.tampered_run(
        _write("run.json", b"{")))], 2, ["run.json", "not a readable"]),
    ("resume-edited-not-resealed", lambda ws: ["resume", str(ws.tampered_run(
        _edit_json("checkpoint.json", reseal=False, k_next=100)))], 2,
     ["checkpoint.json", "sha256"]),
    ("resume-state-value-edited", lambda ws: ["resume", str(ws.tampered_run(
        _edit_doc("fmu_states", _state_x, reseal=False)))], 2, ["checkpoint.json", "sha256"]),
    ("resume-duplicate-json-key", lambda ws: ["resume", str(ws.tampered_run(
        lambda run: (run / "checkpoint.json").write_text(
            (run / "checkpoint.json").read_text()[:-1] + ', "k_next": 5}')))], 2,
     ["checkpoint.json", "duplicate key"]),
    ("resume-deeply-nested", lambda ws: ["resume", str(ws.tampered_run(
        _write("checkpoint.json", b"[" * 100_000 + b"]" * 100_000)))], 2,
     ["checkpoint.json", "nested too deeply"]),
    ("resume-run-json-bad-algorithm", lambda ws: ["resume", str(ws.tampered_run(
        _edit_run_json(algorithm="nonexistent")))], 2, ["run.json", "algorithm"]),
    ("resume-run-json-negative-checkpoint-every", lambda ws: ["resume", str(ws.tampered_run(
        _edit_run_json(checkpoint_every=-0.1)))], 2, ["run.json", "checkpoint_every"]),
    ("resume-rows-negative", lambda ws: ["resume", str(ws.tampered_run(
        _edit_checkpoint(rows=-1)))], 2, ["checkpoint.json", "rows"]),
    ("scenario-deeply-nested", lambda ws: ["run", str(ws.scenario(
        "description: " + "[" * 900 + "]" * 900 + "\n"))], 2, ["s.yaml", "nested too deeply"]),
    ("cli-checkpoint-every-not-whole-steps", lambda ws: ["run", str(ws.scenario()),
                                                         "--checkpoint-every", "0.15"], 2,
     ["--checkpoint-every", "whole number of steps"]),
    ("system-connection-from-a-parameter", lambda ws: ["run", str(ws.scenario(system=str(
        ws.system(LOOP.read_text().replace("../../build", str(REPO / "build")).replace(
            "../contracts", str(REPO / "scenarios" / "contracts"))
                  .replace("carrier.x -> sensor.x", "carrier.x0 -> sensor.x")))))], 2,
     ["sys.yaml", "carrier.x0 is a parameter, not an output"]),
    ("system-input-fed-twice", lambda ws: ["run", str(ws.scenario(system=str(ws.system(
        LOOP.read_text().replace("../../build", str(REPO / "build")).replace(
            "../contracts", str(REPO / "scenarios" / "contracts"))
        .replace("connections:\n", "connections:\n  - carrier.x -> esc.R\n")))))], 2,
     ["sys.yaml", "esc.R", "already fed"]),
    ("resume-nothing-there", lambda ws: ["resume", str(ws.root / "empty")], 2,
     ["empty", "no checkpoint to resume"]),
]


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory) -> Path:
    ours()
    run = tmp_path_factory.mktemp("checkpointed") / "run"
    assert main(["run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "25",
                 "--checkpoint-every", "10", "--out", str(run)]) == 0
    return as_if_killed(run)


def _snapshot(root: Path, skip: Path | None) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*")
            if p.is_file() and not (skip and (p == skip or skip in p.parents))}


def _out_of(argv: list[str], root: Path) -> Path:
    """The folder a case may write: its --out, the resumed folder, or run's default."""
    if argv[0] == "resume":
        return Path(argv[1])
    return Path(argv[argv.index("--out") + 1]) if "--out" in argv else root / "runs" / "latest"


def test_the_table_holds_at_least_40_cases_and_the_readme_says_how_many():
    assert len(CASES) >= 40 and len({c[0] for c in CASES}) == len(CASES)
    readme = " ".join((REPO / "README.md").read_text().split())
    assert f"a table of {len(CASES)} hostile inputs" in readme


@pytest.mark.parametrize("case, build, code, needles", CASES, ids=[c[0] for c in CASES])
def test_hostile_input(case, build, code, needles, tmp_path, checkpointed, capsys, monkeypatch):
    private = tmp_path / "tmp"  # the master's temporary folders must all be gone afterwards
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    ws_root = tmp_path / "ws"
    ws_root.mkdir()
    monkeypatch.chdir(ws_root)
    ws = Workspace(ws_root, ours(), checkpointed)
    argv = build(ws)
    out = _out_of(argv, ws_root)
    guarded = None if argv[0] == "resume" else out  # a refused resume changes its folder not
    before = _snapshot(tmp_path, guarded)
    capsys.readouterr()
    assert main(argv) == code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err and captured.out == ""
    for needle in needles:
        assert needle in err, f"{needle!r} not in {err!r}"
    assert "SECRETHASH" not in err and "root:" not in err
    assert _snapshot(tmp_path, guarded) == before
    assert not any(private.iterdir()), list(private.iterdir())
    assert not (ws_root / "PWNED").exists()


# --- whole processes: concurrency, a full disk, Ctrl-C, stale folders ---------------------------
def _cli(*args: str, **kw) -> subprocess.Popen:
    kw.setdefault("preexec_fn", default_sigint)
    return subprocess.Popen([sys.executable, "-m", "lidar_esc.cli", *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_a_second_writer_is_refused_and_the_first_run_is_intact(tmp_path, children):
    """Two runs into one --out: the second exits 2 naming the lock, with or without
    --overwrite, and the first's results equal the same run alone. The first stops itself
    holding the lock, just before it opens results.csv, so the two always overlap."""
    ours()
    sc = str(REPO / "scenarios" / "default.yaml")
    alone = tmp_path / "alone"
    assert main(["run", sc, "--stop-time", "240", "--out", str(alone)]) == 0
    out = tmp_path / "shared"
    first = _cli("run", sc, "--stop-time", "240", "--out", str(out),
                 env=stop_at("open:results.csv"))
    children.append(first)
    wait_stopped(first)
    for extra in ([], ["--overwrite"]):
        second = _cli("run", sc, "--seed", "2", "--stop-time", "20", "--out", str(out), *extra)
        children.append(second)
        _, err = second.communicate(timeout=PATIENCE)
        assert second.returncode == 2 and "another run is writing there" in err, err
        assert len(err.strip().splitlines()) == 1
    first.send_signal(signal.SIGCONT)
    _, err = first.communicate(timeout=PATIENCE)
    assert first.returncode == 0, err[-2000:]
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert (out / "results.csv").read_bytes() == (alone / "results.csv").read_bytes()
    assert json.loads((out / "summary.json").read_text())["seed"] == 1


def test_overwrite_removes_the_earlier_run_and_its_checkpoint(tmp_path, capsys):
    ours()
    sc = str(REPO / "scenarios" / "default.yaml")
    out = tmp_path / "o"
    assert main(["run", sc, "--stop-time", "25", "--checkpoint-every", "10",
                 "--out", str(out)]) == 0
    assert main(["run", sc, "--stop-time", "5", "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["run", sc, "--stop-time", "5", "--out", str(out), "--overwrite"]) == 0
    assert not (out / "checkpoint.json").exists()  # it cannot splice the old run on the new
    assert len((out / "results.csv").read_text().splitlines()) == 1 + 51
    capsys.readouterr()
    assert main(["resume", str(as_if_killed(out))]) == 2
    assert "no checkpoint to resume" in capsys.readouterr().err


def test_a_full_disk_fails_the_run_with_whole_rows_and_a_summary(tmp_path):
    """RLIMIT_FSIZE stands in for a full disk (Python ignores SIGXFSZ, so writes fail with
    EFBIG): exit 1, one line, results.csv ends on a whole row, summary.json says failed."""
    import resource

    ours()
    out = tmp_path / "o"
    LIMIT = 2_000_000  # above every file an FMU unpacks, below the run's 6 MB of rows

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))

    proc = _cli("run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "2000",
                "--out", str(out), preexec_fn=limit)
    _, err = proc.communicate(timeout=PATIENCE)
    assert proc.returncode == 1 and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and "results.csv" in err
    data = (out / "results.csv").read_bytes()
    assert data.endswith(b"\n") and 0 < len(data) <= LIMIT
    width = len(data.splitlines()[0].split(b","))
    assert all(len(line.split(b",")) == width for line in data.splitlines())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failure"]["component"] == "master"
    assert "File too large" in summary["failure"]["reason"]


# Where each case stops itself (tests/stop_at) for its Ctrl-C; None: once rows are written.
PHASES = {
    "importing-the-cli": "import:lidar_esc.cli",  # the console script's handler only
    "reading-the-scenario": "open:default.yaml",
    "in-an-fmus-python-code": "import:lidar_esc_sensor_",  # the preflight instantiates it
    "the-loop": None,
}


@pytest.mark.parametrize("script, phase", [
    *[("console", p) for p in PHASES],
    *[("module", p) for p in PHASES if p != "importing-the-cli"]])
def test_ctrl_c_at_any_moment_exits_130_without_a_traceback(tmp_path, script, phase, children):
    """From the console script's first statement through loading, preflight and the loop.

    Each case's process stops itself at its phase, says where on stderr, and then takes the
    Ctrl-C there. (Before the console script's first statement CPython owns Ctrl-C: while it
    imports `site` an interrupt is its own fatal error, and nothing of ours has run yet; as
    `python -m lidar_esc.cli` the handler is there from main() on.)"""
    ours()
    out = tmp_path / "o"
    args = ("run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "100000", "--out",
            str(out))
    cmd = ([str(Path(sys.executable).parent / "lidar-esc")] if script == "console"
           else [sys.executable, "-m", "lidar_esc.cli"])
    spec = PHASES[phase]
    proc = subprocess.Popen([*cmd, *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint,
                            env=stop_at(spec) if spec else None)
    children.append(proc)
    if spec:
        wait_stopped(proc)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGCONT)
    else:
        wait_until(lambda: rows_written(out / "results.csv") >= 2, proc, "the loop's rows")
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=PATIENCE)
    lines = err.strip().splitlines()
    if spec:
        event, _, needle = spec.partition(":")
        assert lines and lines[0].startswith(f"stop-at: {event} ") and needle in lines[0], err
        lines = lines[1:]
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(lines) == 1, err
    if spec:  # interrupted before the folder was claimed: nothing was written
        assert lines == ["lidar-esc: interrupted"] and not out.exists()
    else:
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "interrupted" and summary["steps_done"] >= 1
        assert lines[0].startswith("lidar-esc: run interrupted")


def test_folders_a_killed_master_left_are_removed_at_the_next_start(tmp_path, children):
    """SIGKILL leaves the extractions; the next master removes them (their lock is free)."""
    ours()
    private = tmp_path / "tmp"
    private.mkdir()
    env = {**os.environ, "TMPDIR": str(private)}
    proc = _cli("run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "100000",
                "--out", str(tmp_path / "o"), env=env)
    children.append(proc)
    wait_until((tmp_path / "o" / "results.csv").exists, proc, "results.csv")
    proc.kill()
    proc.wait()
    left = [p for p in private.iterdir() if p.name.startswith("cosim_")]
    assert left  # what the kill left behind
    again = _cli("run", str(REPO / "scenarios" / "default.yaml"), "--stop-time", "1",
                 "--out", str(tmp_path / "o2"), env=env)
    children.append(again)
    assert again.wait(timeout=PATIENCE) == 0
    assert not [p for p in private.iterdir() if p.name.startswith("cosim_")]


def test_debug_shows_the_traceback_that_the_boundary_hides(tmp_path):
    for extra, shown in (([], False), (["--debug"], True)):
        proc = _cli(*extra, "run", str(tmp_path / "missing.yaml"))
        _, err = proc.communicate(timeout=PATIENCE)
        assert ("Traceback" in err) == shown
        assert proc.returncode == (1 if shown else 2)


@pytest.mark.parametrize("kind", ["relative-yaml", "ssp"])
def test_a_run_resumes_however_its_scenario_was_named(tmp_path, monkeypatch, kind):
    """The checkpoint's settings digest leaves paths out (a relative path, an SSP's temporary
    extraction): the files' own digests cover them."""
    ours()
    monkeypatch.chdir(REPO)
    if kind == "ssp":
        assert main(["export", "--out", str(tmp_path / "exp")]) == 0
        scenario = str(tmp_path / "exp" / "lidar_esc.ssp")
    else:
        scenario = "scenarios/default.yaml"
    out = tmp_path / "run"
    assert main(["run", scenario, "--stop-time", "20", "--checkpoint-every", "5",
                 "--out", str(out)]) == 0
    whole = (out / "results.csv").read_bytes()
    assert main(["resume", str(out)]) == 0
    assert (out / "results.csv").read_bytes() == whole
