"""The band arithmetic of the reproduction's Tables 5.5 to 5.9 (no runs needed)."""

import math

from lidar_esc.reproduce import bands as bd
from models.identification import Interval


def run(method="model-guided", od=0.6, plant="identified", start=1.0, seed=1, **metrics):
    params = {"sensor.gain": 1.07, "esc.dither_phase": 0.5, "sensor.intensity_noise": 0.1,
              "sensor.psd_limit_m": 4.8, "carrier.x0": 10.0 - start}
    return bd.Run(method, od, plant, start, seed, params, metrics)


def test_a_band_is_the_median_and_the_10_to_90_percent_of_the_runs_and_never_counts():
    b = bd.band([float(v) for v in range(1, 10)] + [math.inf])
    assert (b.median, b.lo, b.hi, b.n) == (5.0, 1.0, 9.0, 10)
    assert bd.band([1.0] + [math.inf] * 9).median == math.inf  # mostly never settled
    assert b.overlaps(Interval(8.5, 12.0)) and not b.overlaps(Interval(9.1, 9.2))


def test_a_thesis_value_is_inside_when_its_printed_interval_meets_the_band():
    runs = [run(final_mean_pn=v) for v in (19.0, 19.6, 20.0, 20.0, 20.0)]
    entry = next(e for e in bd.ENTRIES if e.metric == "final_mean_pn")
    (cell,) = [c for c in bd.cells(runs, (0.6,), (entry,)) if c.method == "model-guided"]
    assert cell.thesis.lo == 19.05 and cell.inside  # Table 5.8: 19.1
    runs = [run(final_mean_pn=20.0)] * 5
    (cell,) = [c for c in bd.cells(runs, (0.6,), (entry,)) if c.method == "model-guided"]
    assert not cell.inside and cell.verdict == "OUTSIDE"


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
