"""README.md typed in order: every command of its ```sh blocks and every ```python snippet
runs, from the README's own text, in a fresh copy of the repository, with no warning noise.

`make test` is the one command not run: it is what runs this test. The copy shares this
checkout's virtual environment (set up by `make`, which `make test` ran before) and its built
FMUs, and keeps the files' times, so `make run` in it only runs the default scenario.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from .fmu_helpers import REPO, ours, ours3

NOISE = re.compile(r"warning|deprecat|traceback|\[debug\]", re.I)
SKIPPED = {"make test"}  # the command that runs this test


def readme_steps(text: str) -> list[tuple[str, str]]:
    """(kind, code) in order: each shell command (continuation lines joined, comments
    dropped) and each Python snippet."""
    steps = []
    for kind, body in re.findall(r"```(sh|python)\n(.*?)```", text, re.S):
        if kind == "python":
            steps.append(("python", body))
            continue
        for command in re.sub(r"\\\n\s*", " ", body).splitlines():
            command = re.sub(r"\s+#.*$", "", command).strip()
            if command and not command.startswith("#") and command not in SKIPPED:
                steps.append(("sh", command))
    return steps


def _copy(dest: Path) -> Path:
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO,
                            capture_output=True, text=True, check=True).stdout.splitlines()
    for name in listed:
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    for built in ("build/fmus", "build/fmus3"):
        shutil.copytree(REPO / built, dest / built, copy_function=shutil.copy2)
    os.symlink(REPO / ".venv", dest / ".venv")
    return dest


def test_the_readme_walks_in_order_with_no_warning_noise(tmp_path):
    installed = REPO / ".venv" / ".installed"
    if not installed.is_file():
        pytest.skip("the README's commands use .venv, which `make` sets up")
    # The copy shares this .venv (a link): a stale one would be reinstalled from the copy, and
    # the checkout's own .venv would then point at a folder the test deletes.
    if installed.stat().st_mtime < (REPO / "pyproject.toml").stat().st_mtime:
        pytest.skip(".venv is older than pyproject.toml; `make test` brings it up to date")
    ours(), ours3()
    steps = readme_steps((REPO / "README.md").read_text())
    assert len(steps) >= 15, "the README lost its commands"
    repo = _copy(tmp_path / "repo")
    env = {**os.environ, "PYTHONWARNINGS": "default"}  # show what a user would see
    for kind, code in steps:
        argv = (["sh", "-c", code] if kind == "sh" else
                [str(repo / ".venv" / "bin" / "python"), "-c", code])
        done = subprocess.run(argv, cwd=repo, capture_output=True, text=True, env=env,
                              timeout=600)
        said = done.stdout + done.stderr
        assert done.returncode == 0, f"{code!r} exited {done.returncode}: {said[-600:]}"
        noisy = [line for line in said.splitlines() if NOISE.search(line)]
        assert not noisy, f"{code!r} printed {noisy[:3]}"
        print(f"ok ({len(said.splitlines())} lines): {code.splitlines()[0][:90]}",
              file=sys.stderr)
    # The export's own README, which the walk wrote: its Python snippets are quiet too.
    export = repo / "runs" / "export"
    for kind, code in readme_steps((export / "README.md").read_text()):
        if kind == "python":
            done = subprocess.run([str(repo / ".venv" / "bin" / "python"), "-c", code],
                                  cwd=export, capture_output=True, text=True, env=env,
                                  timeout=600)
            said = done.stdout + done.stderr
            assert done.returncode == 0, f"export README: {code!r}: {said[-600:]}"
            assert not [line for line in said.splitlines() if NOISE.search(line)], said[:300]


def test_the_readme_lists_every_run_option_with_its_flag_as_the_table_says():
    """README's list of run options is cosim/options.py's table, as `python -m cosim.options
    README.md` writes it: every option by its flag, keyword and scenario key."""
    from cosim.options import BEGIN, END, OPTIONS, markdown

    block = (REPO / "README.md").read_text().partition(BEGIN)[2].partition(END)[0]
    assert block == markdown(), "README's run options are stale: python -m cosim.options README.md"
    rows = {line.split(" | ")[1]: line for line in block.splitlines()[2:]}
    assert set(rows) == {f"`{o.name}`" for o in OPTIONS}
    assert all(o.flag is None or f"| `{o.flag}" in rows[f"`{o.name}`"] for o in OPTIONS)
