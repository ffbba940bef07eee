import csv
import json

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


def test_the_retired_simulate_command_is_gone_in_one_line(capsys):
    """The plain-Python loop is now the same scenario on python: components (test_swaps)."""
    assert main(["simulate"]) == 2
    assert "invalid choice: 'simulate'" in capsys.readouterr().err


def test_a_misspelled_scenario_key_is_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("system: x.yaml\nstop_tme: 10\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "did you mean 'stop_time'" in err and str(bad) in err
    assert not (tmp_path / "o").exists()
