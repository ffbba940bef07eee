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
