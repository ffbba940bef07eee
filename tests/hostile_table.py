"""Issue 25's and issue 35's before/after tables: every case of ``tests/test_hostile2.py``'s
table (or another module's ``CASES``, ``--cases test_hostile3``), run as a command against the
code of a source tree, one process per case.

    python tests/hostile_table.py run TREE OUT.json [--cases MODULE] [CASE ...]
    python tests/hostile_table.py table BEFORE.json AFTER.json [LABEL]   # a markdown row a case

Each case is built as the test builds it (the C Probe FMUs, the planted links, the users'
files, the forged checkpoint), but the scenario files are TREE's and the command is TREE's
``lidar-esc``, in a process of its own with a time limit. A row says the exit code (or that it
was killed after the limit), the last line on stderr (on stdout for exit 0), whether it held a
traceback, whether any file outside the command's own temporary folder changed (created,
changed or deleted), and whether the evil FMU's code, or a user's python: module, ran. Each
process may use at most ``MEMORY_BYTES`` of memory: a case that grows without bound fails
with MemoryError instead of starving the machine. Not a test: pytest does not collect it.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
LIMIT_S = 30.0
MEMORY_BYTES = 3 << 30


def _tests(module: str = "test_hostile2"):
    """tests/ as a package of its own name, so TREE's modules stay first on the path."""
    spec = importlib.util.spec_from_file_location("hostile_tests", HERE / "__init__.py",
                                                  submodule_search_locations=[str(HERE)])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["hostile_tests"] = pkg
    spec.loader.exec_module(pkg)
    return importlib.import_module(f"hostile_tests.{module}"), \
        importlib.import_module("hostile_tests.c_build")


def _bounded() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def _cli(tree: Path, argv: list[str], cwd: Path, env: dict) -> tuple[object, str, str]:
    code = ("import sys; sys.path.insert(0, sys.argv.pop(1)); from lidar_esc.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tree), *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_bounded)
    try:
        out, err = proc.communicate(timeout=LIMIT_S)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return f"killed after {LIMIT_S:g} s", out, err


def run(tree: Path, out: Path, only: list[str] = (), module: str = "test_hostile2") -> None:
    """Every case of ``module`` (or those named in ``only``, added to an existing ``out``)
    against TREE."""
    tree = tree.resolve()
    sys.path.insert(0, str(tree))
    th, cb = _tests(module)
    th.REPO = tree
    th.LOOP = tree / "scenarios" / "default.yaml"
    subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                    "from fmus.build import build_fmus; build_fmus(sys.argv[2])", str(tree),
                    str(tree / "build" / "fmus")], check=True, capture_output=True)
    base = Path(tempfile.mkdtemp(prefix="hostile_table_"))
    fmus = base / "c_fmus"
    fmus.mkdir()
    made = {"probe": cb.probe_fmu(fmus), "evil": cb.probe_fmu(fmus, evil=True),
            "probe3": cb.probe3_fmu(fmus)}
    z = th._zip_edit
    made["nobin"] = z(made["probe"], fmus / "nobin.fmu", drop=lambda n: n.startswith("binaries/"))
    made["nobin3"] = z(made["probe3"], fmus / "nobin3.fmu",
                       drop=lambda n: n.startswith("binaries/"))
    made["badso"] = z(made["probe"], fmus / "badso.fmu", drop=lambda n: n.startswith("binaries/"),
                      extra={"binaries/linux64/Probe.so": b"not an ELF file\n" * 100})
    made["home_writer"] = z(made["nobin"], fmus / "home_writer.fmu",
                            extra={".bashrc": b"echo pwned\n"})
    env0 = {**os.environ, "PYTHONPATH": str(tree)}
    fin = base / "finished"
    fin.mkdir()
    ws0 = th.Workspace(fin, made, fin / "run")
    sc = ws0.scenario("record: [p.y, p.z]\n", stop=2.0)
    _cli(tree, ["run", str(sc), "--checkpoint-every", "1", "--out", str(fin / "run")], fin, env0)
    rows = json.loads(out.read_text()) if only and out.exists() else {}
    for case, build, code, _ in th.CASES:
        if only and case not in only:
            continue
        top = base / case
        (top / "tmp").mkdir(parents=True)
        root = top / "ws"
        root.mkdir()
        ws = th.Workspace(root, made, fin / "run")
        ws.file("victim.txt", "victim\n")
        ws.file("home/.bashrc", "the user's own\n")
        (top / "home").mkdir(exist_ok=True)  # where the climbing names lead: HOME/.bashrc
        (top / "home" / ".bashrc").write_text("the user's own\n")
        marker = top / "MARKER"
        env = {**env0, "TMPDIR": str(top / "tmp"), "PROBE_MARKER": str(marker)}
        if case.startswith("dask"):
            env["DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT"] = "abc"
        cwd = os.getcwd()
        os.chdir(root)
        try:
            argv = build(ws)
        except Exception as exc:  # noqa: BLE001 - a case this tree cannot be set up for
            rows[case] = {"exit": f"not built ({type(exc).__name__}: {exc})"[:120]}
            continue
        finally:
            os.chdir(cwd)
        marker.unlink(missing_ok=True)  # (a build may have imported a module itself)
        before = th._snapshot(top)  # the workspace, the user's home and the temporary folder
        exit_code, stdout, err = _cli(tree, argv, root, env)
        while th._HOLDERS:
            th._HOLDERS.pop().release()
        after = th._snapshot(top)
        changed = sorted(k for k in set(before) | set(after)
                         if before.get(k) != after.get(k) and k != "MARKER")
        lines = [line for line in err.strip().splitlines() if line.strip()]
        said = lines or [line for line in stdout.strip().splitlines() if line.strip()]
        rows[case] = {"exit": exit_code, "expected": code, "line": said[-1][:400] if said else "",
                      "lines": len(lines), "traceback": "Traceback" in err,
                      "outside_changed": changed[:3] + (["..."] if len(changed) > 3 else []),
                      "code_ran": marker.exists()}
        print(case, rows[case]["exit"], flush=True)
    out.write_text(json.dumps(rows, indent=1))
    shutil.rmtree(base, ignore_errors=True)


def _cell(row: dict) -> str:
    if "line" not in row:
        return str(row["exit"])
    notes = []
    if row["traceback"] or row["lines"] > 1:
        notes.append(f"{row['lines']} lines" + (", traceback" if row["traceback"] else ""))
    if row["outside_changed"]:
        notes.append("changed: " + ", ".join(row["outside_changed"]))
    if row["code_ran"]:
        notes.append("the user's code ran")
    text = re.sub(r"/\S*/hostile_table_[^/]+/(finished/|c_fmus/|[^/]+/(ws/)?)", "",
                  row["line"]).replace("|", "\\|")[:120]
    return f"exit {row['exit']}: {text}" + (f" [{'; '.join(notes)}]" if notes else "")


def table(before: Path, after: Path, label: str = "a62b607") -> None:
    b, a = json.loads(before.read_text()), json.loads(after.read_text())
    print(f"| case | before ({label}) | after |\n|---|---|---|")
    for case in a:
        print(f"| {case} | {_cell(b.get(case, {'exit': 'not run'}))} | {_cell(a[case])} |")


if __name__ == "__main__":
    mode, first, second, *rest = sys.argv[1:]
    if mode == "run":
        module = rest.pop(rest.index("--cases") + 1) if "--cases" in rest else "test_hostile2"
        run(Path(first), Path(second), [c for c in rest if c != "--cases"], module)
    else:
        table(Path(first), Path(second), *rest)
