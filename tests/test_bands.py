"""The band arithmetic of the reproduction's Tables 5.5 to 5.9, scored as forecasts, and the
conditioning on the ESC-only rows (no runs needed)."""

import math

import numpy as np
import pytest

from lidar_esc.reproduce import bands as bd
from lidar_esc.reproduce import forecast as fc
from lidar_esc.reproduce import posterior as po
from models.identification import Interval


def run(method="model-guided", od=0.6, plant="identified", start=1.0, seed=1, noise=0.1,
        psd=4.8, **metrics):
    params = {"sensor.gain": 1.07, "esc.dither_phase": 0.5, "sensor.intensity_noise": noise,
              "sensor.psd_limit_m": psd, "carrier.x0": 10.0 - start}
    return bd.Run(method, od, plant, start, seed, params, metrics)


def test_a_band_is_the_median_and_the_10_to_90_percent_of_the_runs_and_never_counts():
    b = bd.band([float(v) for v in range(1, 10)] + [math.inf])
    assert (b.median, b.lo, b.hi, b.n) == (5.0, 1.0, 9.0, 10)
    assert bd.band([1.0] + [math.inf] * 9).median == math.inf  # mostly never settled
    assert b.overlaps(Interval(8.5, 12.0)) and not b.overlaps(Interval(9.1, 9.2))


def test_weighted_quantiles_are_numpys_inverted_cdf_for_equal_weights():
    rng = np.random.default_rng(3)
    for n in (1, 7, 10, 48):
        v = rng.normal(size=n)
        got = fc.weighted_quantiles(v, np.ones(n), (0.1, 0.5, 0.9))
        assert got == list(np.quantile(v, (0.1, 0.5, 0.9), method="inverted_cdf"))
    assert fc.weighted_quantiles([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], (0.1,)) == [3.0]


def test_the_interval_score_is_width_plus_ten_times_the_miss():
    assert fc.interval_score(2.0, 4.0, 3.0) == 2.0
    assert fc.interval_score(2.0, 4.0, 5.0) == pytest.approx(2.0 + 10 * 1.0)
    assert fc.interval_score(2.0, math.inf, 3.0) == math.inf
    f = fc.Forecast.of(range(11), 5.0, Interval(4.5, 5.5))
    assert f.quantiles == (5.0, 1.0, 9.0) and f.score == pytest.approx(8.0 / 5.0)
    assert f.pit == pytest.approx((5 + 0.5) / 11) and f.in_printed == pytest.approx(1 / 11)


def test_inside_needs_the_value_in_the_band_and_a_tenth_of_the_runs_in_its_interval():
    entry = next(e for e in bd.ENTRIES if e.metric == "final_mean_pn")
    runs = [run(final_mean_pn=v) for v in [18.0] * 5 + [19.1] + [20.0] * 4]
    (cell,) = [c for c in bd.cells(runs, (0.6,), (entry,)) if c.method == "model-guided"]
    assert cell.forecast.covered and cell.forecast.in_printed == pytest.approx(0.1)
    assert cell.inside and cell.verdict == "INSIDE"  # Table 5.8: 19.1
    wide = [run(final_mean_pn=v) for v in [18.0] * 5 + [20.0] * 5]  # holds 19.1, none near
    (cell,) = [c for c in bd.cells(wide, (0.6,), (entry,)) if c.method == "model-guided"]
    assert cell.forecast.covered and not cell.inside  # a band that agrees only by its width
    never = [run(settling_time_trend_s=v) for v in [10.0] * 8 + [math.inf] * 2]
    (cell,) = [c for c in bd.cells(never, (0.6,), bd.ENTRIES[:1]) if c.method == "model-guided"]
    assert cell.verdict == fc.NO_EVIDENCE and not cell.forecast.covered


def test_the_pit_histogram_counts_entries_per_fifth():
    fs = [fc.Forecast.of(range(10), y, Interval(y - 0.5, y + 0.5)) for y in (-1.0, 4.0, 20.0)]
    assert fc.pit_histogram(fs) == [1, 0, 1, 0, 1]
    assert fc.wilson(0.5, 100) == pytest.approx((0.419, 0.581), abs=0.002)


def test_the_gain_effect_pairs_runs_that_share_start_and_seed():
    runs = [run(start=s, seed=k, final_mean_range_m=s + 0.3) for s in (1.0, 2.0) for k in (1, 2)]
    runs += [run(plant="calibrated", start=s, seed=1, final_mean_range_m=s) for s in (1.0, 2.0)]
    pairs = bd.paired(runs, "model-guided", 0.6, "final_mean_range_m")
    assert sorted(pairs) == [(1.3, 1.0), (2.3, 2.0)]


def test_consistent_starts_are_those_whose_runs_span_the_entry():
    runs = [run(start=1.0, settling_time_trend_s=v) for v in (10.0, 20.0)]
    runs += [run(start=3.0, settling_time_trend_s=v) for v in (1.0, 2.0)]
    m = "settling_time_trend_s"
    assert bd.consistent_starts(runs, "model-guided", 0.6, m, Interval(13.5, 14.5)) == [1.0]
    assert bd.consistent_starts(runs, "model-guided", 0.6, m, Interval(13.5, 14.5),
                                also=lambda r: r.value(m) < 15) == []


def _esc_only(start, noise, close):
    """An ESC-only run at OD 0.6 whose metrics sit on the thesis row, or off it."""
    good = {"settling_time_trend_s": 175.0, "final_mean_esc_cost": 3.2,
            "final_mean_intensity": 433.0, "final_mean_pn": 19.4, "final_mean_fov": 3.3}
    bad = {k: v * 1.5 for k, v in good.items()}
    return run("esc-only", start=start, noise=noise, **(good if close else bad))


def test_conditioning_weighs_the_runs_near_the_esc_only_row_and_moves_the_shared_start():
    """Runs from start 1 m land on the row, from 3 m off it: the posterior puts its weight on
    1 m, and a model-guided run from 1 m weighs more under the same-start hypothesis only."""
    eo = [_esc_only(s, n, s == 1.0) for s in (1.0, 3.0) for n in (0.05, 0.1, 0.15)]
    mg = [run(start=s, noise=0.1, settling_time_trend_s=10.0) for s in (1.0, 3.0)]
    c = po.condition(eo + mg, 0.6)
    assert c.w[:3].min() > 10 * c.w[3:].max()
    shared, own = c.v[po.SHARED], c.v[po.INDEPENDENT]
    assert shared[0] > 5 * shared[1] and own[0] == pytest.approx(own[1])


def test_an_entry_no_run_reaches_is_the_models_discrepancy_not_a_selection():
    """A constant offset on every run (the model cannot reach the entry) weighs them alike."""
    eo = [_esc_only(s, 0.1, True) for s in (1.0, 2.0, 3.0)]
    eo = [bd.Run(r.method, r.od, r.plant, r.start, r.seed, r.params,
                 {**r.metrics, "final_mean_esc_cost": 90.0}) for r in eo]
    w = po.abc_weights(eo, 0.6)
    assert w == pytest.approx(np.ones(3))


def test_a_density_ratio_is_one_where_the_weights_say_nothing():
    x = np.linspace(0.0, 0.2, 21)
    ratio = po.density_ratio(po.NOISE, x, np.ones(21), np.array([0.05, 0.15]))
    assert ratio == pytest.approx([1.0, 1.0])
    ratio = po.density_ratio(po.NOISE, x, (x < 0.1).astype(float), np.array([0.0, 0.2]))
    assert ratio[0] > 1.5 > 0.5 > ratio[1]


def test_the_joint_headline_counts_runs_that_meet_table_5_5_and_the_range_together():
    from lidar_esc.reproduce import held_out as ho

    both = run(od=1.9, settling_time_trend_s=18.0, final_mean_range_m=1.85)  # 17 s, [1.78, 1.95]
    late = run(od=1.9, settling_time_trend_s=30.0, final_mean_range_m=1.85)
    short = run(od=1.9, settling_time_trend_s=17.0, final_mean_range_m=1.6)
    counts = ho.joint([both, late, short], (1.9,))
    assert counts[("model-guided", 1.9)] == (1, 3, pytest.approx(1 / 3))
    assert ho.joint([both, late, short], (1.9,), tol=0.8)[("model-guided", 1.9)][0] == 2


def test_the_ei1_hypothesis_is_checked_on_the_runs_that_end_in_the_implied_range():
    """OD 0.6: the thesis's 4.27 to 4.35 m is EI1's 4.7 m less delta0."""
    from lidar_esc.reproduce import held_out as ho

    thesis = {"settling_time_trend_s": 14.0, "final_mean_esc_cost": 10.6,
              "final_mean_intensity": 449.0, "final_mean_pn": 19.1, "final_mean_fov": 3.1}
    ei1 = [run(handover_ei=1, final_mean_range_m=4.31, seed=k, **thesis) for k in range(4)]
    ei2 = [run(handover_ei=2, final_mean_range_m=3.5, seed=k, **{**thesis, "final_mean_fov":
                                                                2.1}) for k in range(4)]
    weights = {id(r): 1.0 for r in ei1 + ei2}
    text, (check,) = ho.ei_split(ei1 + ei2, weights)
    assert check.verdict == "PASS" and "4 of 4 in-range runs under EI1" in check.measured
    assert "| EI1 (4.7 m) | 4 of 8 |" in text
    text, (check,) = ho.ei_split(ei2, {id(r): 1.0 for r in ei2})
    assert check.verdict == "no evidence"
