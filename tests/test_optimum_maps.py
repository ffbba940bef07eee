"""The optimum maps kept in models/data/optimum_maps.json: what optimum_map computes, bit for
bit, and what ``improved`` reads instead of computing them in every process."""

import dataclasses
import json

import numpy as np
import pytest

from models import model_guided
from models.cost import COST_PRESETS
from models.optimum_maps import PATH, committed_map, computed_maps


def test_the_kept_maps_are_what_optimum_map_computes():
    """`python -m models.optimum_maps` writes them again if this fails."""
    assert json.loads(PATH.read_text()) == computed_maps()


def test_improved_reads_the_kept_map_and_computes_no_other(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("computed although the file holds it")

    monkeypatch.setattr(model_guided, "optimum_map", refuse)
    model_guided._cached_map.cache_clear()
    try:
        esc = model_guided.build_model_guided("improved", cost="deployed")
        kept = committed_map(COST_PRESETS["deployed"], 0.5, 4.8)
        np.testing.assert_array_equal(esc.optimum_map.ranges, kept.ranges)
    finally:
        model_guided._cached_map.cache_clear()


@pytest.mark.parametrize("change", [{"cost": "other"}, {"r_max": 4.7}])
def test_a_cost_or_range_the_file_does_not_hold_is_computed(change):
    cost = COST_PRESETS["deployed"]
    if "cost" in change:
        cost = dataclasses.replace(cost, I_star=350.0)
    assert committed_map(cost, 0.5, change.get("r_max", 4.8)) is None
    assert committed_map(COST_PRESETS["deployed"], 0.5, 4.8) is not None
