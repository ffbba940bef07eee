"""The scenario and sweep files are data, written from the one list of ODs and the one map of
speed laws by scenarios/generate.py: the committed files must equal what it writes."""

import importlib.util

from .fmu_helpers import REPO


def test_committed_scenarios_and_sweeps_equal_what_generate_writes():
    spec = importlib.util.spec_from_file_location("generate", REPO / "scenarios" / "generate.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    files = generate.files()
    assert len(files) > 50
    stale = [str(p.relative_to(REPO)) for p, text in files.items()
             if not p.exists() or p.read_text() != text]
    assert not stale, f"run python scenarios/generate.py: {stale}"
