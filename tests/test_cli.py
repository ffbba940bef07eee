import csv
import json

import pytest

from cosim.errors import ConfigError
from cosim.run import run_scenario
from lidar_esc.cli import main
from models.thesis_tables import TABLE_5_4_PER_OD

from .fmu_helpers import REPO, ours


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


def test_the_library_says_overwrite_true_and_the_command_line_says_its_flags(tmp_path, capsys):
    """The same refusal (an earlier run in the folder) in each one's own words."""
    ours()
    scenario, out = REPO / "scenarios" / "default.yaml", tmp_path / "o"
    run_scenario(scenario, out, stop_time=0.5, progress=False, plot=False)
    with pytest.raises(ConfigError) as refused:
        run_scenario(scenario, out, stop_time=0.5, progress=False, plot=False)
    said = str(refused.value)
    assert said.startswith(f"out={out}:") and "pass overwrite=True" in said and "--" not in said
    assert main(["run", str(scenario), "--stop-time", "0.5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}:" in err and "add --overwrite" in err and "another --out" in err
    assert "overwrite=True" not in err and "out=" not in err


def test_train_ei_writes_under_runs_unless_told_otherwise():
    """The tour leaves the checkout clean; `make train-ei` names the committed weights."""
    from lidar_esc.cli import build_parser

    assert build_parser().parse_args(["train-ei"]).out == "runs/ei_mlp.json"
    recipe = (REPO / "Makefile").read_text().split("\ntrain-ei:", 1)[1].split("\n\n", 1)[0]
    assert "--out models/data/ei_mlp.json" in recipe
