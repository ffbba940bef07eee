"""The canonical corridor as a forecast: the report's paragraph from given draws, its Wilson
95 % interval, the draws the reproduction selects, and the method it leaves out."""

import re

import pytest

from lidar_esc.reproduce import corridor_forecast as cf
from lidar_esc.reproduce.forecast import wilson
from lidar_esc.reproduce.runs import run_matrix

BASE = {k: v[2] for k, v in cf.UNKNOWNS.items()}


def draw(method, passed, gain, stop=None, seed=2, **values):
    return cf.Draw(method, seed, {**BASE, "sensor.gain": gain, **values}, passed, stop)


def test_the_wilson_95_interval_of_16_of_60():
    # (p + z^2/2n) / (1 + z^2/n) -/+ z sqrt(p(1-p)/n + z^2/4n^2) / (1 + z^2/n), z = 1.96
    assert wilson(16 / 60, 60, cf.Z95) == pytest.approx((0.171, 0.390), abs=0.001)


def test_the_paragraph_states_the_shares_the_stops_and_the_canonical_draw_from_its_numbers():
    draws = ([draw("model-guided", 70.0 + k, 0.97) for k in range(3)]
             + [draw("model-guided", None, 1.05, stop=(7.4, 101.7)),
                draw("model-guided", None, 1.06)]
             + [draw("improved", 90.0, 0.97) for _ in range(4)]
             + [cf.Draw("improved", 2, {**BASE, "sensor.gain": 0.97}, None, (8.5, 150.0), True)])
    canonical = draw("model-guided", None, 1.0, stop=(7.425, 101.7), seed=1)
    text = cf.paragraph(draws, canonical)
    lo, hi = wilson(3 / 5, 5, cf.Z95)
    assert f"| model-guided | 5 | 3 (60% [{lo:.0%}, {hi:.0%}]) | 71.0 (70.0 to 72.0) | 1 | 0 | " \
           "1: y 7.4 (7.4 to 7.4) m, t 101.7 (101.7 to 101.7) s |" in text
    assert "| improved | 5 | 4 (80% [" in text and "| 90.0 (90.0 to 90.0) | 0 | 1 | 0 |" in text
    assert "stops its lateral motion for good at y = 7.42 m, t = 101.7 s" in text
    assert "plant gain 1, seed 1" in text and "40% of the draws share its outcome (not " \
                                               "passing)" in text
    # the gain splits the draws (every pass at 0.97, none at 1.05 and 1.06); the unknowns the
    # draws do not vary are left out of that table
    assert "The plant gain splits the draws most: 7 of 8 pass at or below 1.02, 0 of 2 above " \
           "it; the passing draws' plant gain lies in 0.97 to 0.97." in text
    assert not re.search(r"\| PSD limit \|", text)
    assert "esc-only is not run" in text and "by construction" in text


def test_a_canonical_draw_that_passes_with_every_draw_is_named_so():
    draws = [draw("improved", 80.0, 1.0 + 0.01 * k) for k in range(4)]
    text = cf.paragraph(draws, draw("improved", 75.5, 1.0, seed=1))
    assert "improved passes the smooth metal at 75.5 s; every draw shares its outcome " \
           "(passing)." in text


def test_the_paragraph_names_no_splitting_unknown_where_none_splits_the_draws():
    every = [draw("improved", 80.0, 1.0 + 0.01 * k, **{"esc.dither_phase": 0.5 * k})
             for k in range(4)]
    text = cf.paragraph(every, None)
    assert "splits the draws most" not in text and "every half passes alike" in text
    none = [draw("improved", None, 1.0 + 0.01 * k) for k in range(4)]
    assert "No draw passes" in cf.paragraph(none, None)


def test_the_canonical_sentence_says_still_moving_and_when_nothing_compares():
    moving = cf.Draw("model-guided", 1, BASE, None, (8.6, 149.9), True)
    text = cf.paragraph([draw("model-guided", 70.0, 0.97), draw("model-guided", None, 1.05)],
                        moving)
    assert "is still moving along the corridor when the run ends, at y = 8.60 m" in text
    assert "for good" not in text.split("The canonical file itself")[1]
    alone = cf.paragraph([draw("improved", 70.0, 0.97), draw("improved", None, 1.05)], moving)
    assert "no draw of model-guided was run to compare it with" in alone and "nan" not in alone


def test_a_single_draw_gives_no_empty_table_and_its_od_and_material_are_the_runs():
    one = cf.Draw("model-guided", 1, BASE, 70.0, od=0.6, after="wood_wall_mix")
    text = cf.paragraph([one], None)
    assert "lower and the upper half" not in text and "| unknown | drawn |" not in text
    assert "at OD 0.6 from the same start" in text and "reaches the `wood_wall_mix`" in text


def test_only_esc_only_never_starts_the_lateral_motion():
    assert cf.lateral_never_starts("esc-only")
    assert not cf.lateral_never_starts("thesis-deployed")
    assert not cf.lateral_never_starts("improved")


def test_the_forecast_runs_its_own_draws_at_od_0_whatever_the_seeds_and_ods():
    experiments = ("corridor_forecast", "corridor_canonical")
    _, specs = run_matrix([1], ods=(1.9,), experiments=experiments)
    drawn = [s for s in specs if s.experiment == "corridor_forecast"]
    assert len(drawn) == 120 and {s.od for s in specs} == {"0"}
    assert [s.method for s in specs if s.experiment == "corridor_canonical"] == ["model-guided"]
    by = {(s.method, s.seed): dict(s.params) for s in drawn}  # both methods meet each draw
    for seed in range(1, 61):
        mg, imp = by["model-guided", seed], by["improved", seed]
        assert all(mg[k] == imp[k] for k in cf.UNKNOWNS)
    _, reduced = run_matrix([1], ods=(0.6,), experiments=experiments,
                            corridor_draws=1)
    assert sorted((s.experiment, s.method, s.seed) for s in reduced) == [
        ("corridor_canonical", "model-guided", 1), ("corridor_forecast", "improved", 1),
        ("corridor_forecast", "model-guided", 1)]
