import csv
import json
import math

import pytest

from lidar_esc.cli import main
from models.thesis_tables import TABLE_5_4_PER_OD


def test_collect_writes_the_documented_columns(tmp_path):
    out = tmp_path / "c.csv"
    assert main(["collect", "--od", "1.3", "--target", "wooden_door", "--seed", "1",
                 "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["od", "target", "R", "I", "beta", "PN", "FOV", "valid"]
    assert float(rows[0]["R"]) == pytest.approx(0.5, abs=0.03)
    assert rows[-1]["valid"] == "0"  # it runs out to where returns vanish


def test_offline_json(capsys):
    assert main(["offline", "--models", "thesis", "--cost", "deployed", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["r_min_m"] == 0.5 and doc["r_max_m"] == 4.7
    assert set(doc["per_od"]) == {str(od) for od in TABLE_5_4_PER_OD}
    assert doc["per_od"]["1.9"] == pytest.approx(1.56, abs=0.01)


def test_simulate_writes_results_summary_and_plot(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "scenarios/plain/default.yaml", "--stop-time", "30",
                 "--out", str(out)]) == 0
    header = (out / "results.csv").open().readline().strip().split(",")
    assert header[0] == "time" and "R_ref" in header
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and math.isfinite(summary["wall_time_s"])
    assert (out / "plot.png").stat().st_size > 10_000


def test_a_misspelled_scenario_key_is_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("methd: improved\n")
    assert main(["simulate", "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "did you mean 'method'" in err and str(bad) in err
    assert not (tmp_path / "o").exists()
