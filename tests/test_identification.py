"""The in-experiment plant is identified from the ESC-only rows alone (issue 24)."""

import math

import pytest

from models import identification as idf
from models import thesis_tables as tt


def _without_model_guided(value: float) -> dict:
    """Tables 5.6 to 5.9 with every model-guided entry replaced by ``value``."""
    return {k: {"model-guided": (value,) * 4, "esc-only": t["esc-only"]}
            for k, t in idf.TABLES.items()}


@pytest.mark.parametrize("od", tt.TABLE_5_5_ODS)
@pytest.mark.parametrize("value", [math.nan, 1e6, -3.0])
def test_no_model_guided_number_enters_the_identification(od, value):
    tables = _without_model_guided(value)
    assert idf.identified_gain(od, tables) == idf.identified_gain(od)
    assert idf.scatter(idf.IDENTIFICATION_ROWS, od, tables=tables) == idf.scatter(
        idf.IDENTIFICATION_ROWS, od)


def test_the_identified_gain_brackets_the_esc_only_intensity_ratio():
    """thesis-facts computes the ESC-only ratios 1.020 / 1.071 / 1.065 / 1.154 from the printed
    values; each lies inside the interval the printed precision allows, and the interval is
    no wider than that precision can make it."""
    for od, ratio in zip(tt.TABLE_5_5_ODS, (1.020, 1.071, 1.065, 1.154), strict=True):
        g = idf.identified_gain(od)
        assert g.lo < ratio < g.hi and g.hi - g.lo < 0.08


def test_printed_entries_become_intervals_and_pn_never_exceeds_20():
    assert idf.printed(460) == idf.Interval(459.5, 460.5)
    iv = idf.printed(19.1)
    assert (iv.lo, iv.hi) == pytest.approx((19.05, 19.15))
    assert idf.printed(20, cap=20.0).hi == 20.0


def test_an_inconsistent_final_state_is_named():
    """Table 5.6's ESC-only OD 0 cost (17.6) is below J of its own means (about 25.8)."""
    assert not idf.consistent("esc-only", 0.0)
    assert idf.consistent("esc-only", 0.6) and idf.consistent("model-guided", 1.9)


def test_the_noise_bound_is_where_the_still_sensor_reaches_the_esc_only_scatter():
    bound = idf.scatter(idf.IDENTIFICATION_ROWS, 0.6).hi
    state = idf.final_state(idf.IDENTIFICATION_ROWS, 0.6)
    gain = idf.identified_gain(0.6).mid
    at = idf.noise_scatter(idf.INTENSITY_NOISE_MAX, 0.6, state.R.mid, gain)
    beyond = idf.noise_scatter(idf.INTENSITY_NOISE_MAX + 0.02, 0.6, state.R.mid, gain)
    assert at <= bound < beyond


@pytest.mark.parametrize("od", tt.TABLE_5_5_ODS)
def test_the_model_guided_gain_prior_never_sees_its_own_ods_model_guided_row(od):
    """Leave-one-OD-out: the held-out OD's model-guided row can be anything; another OD's row
    moves the prior (it is what the prior is made from)."""
    i = tt.TABLE_5_5_ODS.index(od)

    def with_row(at: int, factor: float) -> dict:
        out = {k: {m: tuple(v) for m, v in t.items()} for k, t in idf.TABLES.items()}
        row = list(out["I"]["model-guided"])
        row[at] *= factor
        out["I"]["model-guided"] = tuple(row)
        return out

    base = idf.model_guided_gain(od)
    assert idf.model_guided_gain(od, tables=with_row(i, 1.5)) == base
    other = (i + 1) % 4
    assert idf.model_guided_gain(od, tables=with_row(other, 1.5)) != base
    assert idf.model_guided_gain(od, pooled=True, tables=with_row(i, 1.5)) != idf.model_guided_gain(
        od, pooled=True)
    g = idf.identified_gain(od)
    assert base.lo < g.lo and base.hi > g.hi  # it covers the ESC-only plant, and more
