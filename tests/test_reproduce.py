import re

from cosim.reproduce.report import reproduce
from cosim.reproduce.runs import METHODS


def test_reduced_reproduction_builds_a_report_with_numbers(tmp_path):
    """One OD, one seed: the report builds, every run directory exists, the tables hold numbers."""
    path, _ = reproduce(tmp_path, seeds=(1,), ods=(1.9,), targets=("wooden_door",),
                        log=lambda *_: None)
    text = path.read_text()
    for section in ("## 1. Data fitting", "## 2. Off-line optimum", "## 3. EI classifier",
                    "## 4. Experiment I", "## 5. Experiment II", "## 6. Environment change",
                    "## 7. Discussion", "## Acceptance checks"):
        assert section in text
    for method in METHODS:
        run = tmp_path / "runs" / "experiment1" / method / "wooden_door" / "od1.9" / "seed1"
        assert (run / "results.csv").exists() and (run / "summary.json").exists()
    settling = next(line for line in text.splitlines() if line.startswith("| model-guided |"))
    assert re.search(r"\| \d+\.\d \(\d+\.\d to \d+\.\d\) \| 17 \|", settling), settling
    for fig in ("fig5_7_intensity.png", "fig5_8_pn.png", "fig_envchange.png",
                "fig5_11_wooden_door_improved.png", "fig5_16_model-guided.png"):
        assert (tmp_path / fig).stat().st_size > 5_000


def test_a_run_that_fails_stops_the_report_and_leaves_no_stale_results(tmp_path, monkeypatch):
    """A failed run must not let an old result of the same run into the report."""
    import pytest

    from cosim.errors import RunsFailedError
    from cosim.reproduce import report, runs

    matrix = runs.run_matrix
    def one_bad_run(seeds, **kw):
        specs = matrix(seeds, **kw)
        bad = specs[0]
        return [runs.RunSpec(bad.experiment, bad.method, bad.target, bad.od, bad.seed,
                             bad.scenario, bad.sets + ("esc.no_such_variable=1",))] + specs[1:]
    monkeypatch.setattr(report, "run_matrix", one_bad_run)
    stale = tmp_path / "runs" / "experiment1" / METHODS[0] / "wooden_door" / "od1.9" / "seed1"
    stale.mkdir(parents=True)
    (stale / "summary.json").write_text("{}")
    with pytest.raises(RunsFailedError, match="1 of .* runs did not complete"):
        reproduce(tmp_path, seeds=(1,), ods=(1.9,), targets=("wooden_door",), workers=1,
                  log=lambda *_: None)
    assert not (stale / "summary.json").exists()
    assert not (tmp_path / "report.md").exists()
