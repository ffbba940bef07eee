"""Run metrics: the two settling definitions of Table 5.5 and the corridor's segment views."""

import numpy as np
import pytest

from models.corridor import segment_views
from models.run_metrics import DITHER_PERIOD_S, settling_time, settling_time_trend
from models.thesis_tables import TABLE_5_8_PN, TABLE_5_9_FOV, implied_final_range

T = np.arange(0.0, 300.0, 0.1)


def ramp_then_dither(amplitude: float, arrive: float = 30.0) -> np.ndarray:
    R = 2.0 + amplitude * np.sin(0.5 * T)
    R[T < arrive] = 1.0 + T[T < arrive] / arrive
    return R


def test_a_dither_wider_than_the_band_never_settles_raw_but_its_trend_does():
    R = ramp_then_dither(0.3)  # +/-0.3 m about 2 m, a 10 % band of +/-0.2 m
    assert settling_time(T, R) is None or settling_time(T, R) > 290
    assert settling_time_trend(T, R) == pytest.approx(24.0, abs=1.0)  # the ramp reaches 1.8 m


def test_the_trend_cannot_settle_before_r_first_reaches_the_band():
    """A centred mean looks half a period ahead; a fast approach is still counted."""
    R = ramp_then_dither(0.05, arrive=3.0)
    assert settling_time_trend(T, R) >= float(T[np.argmax(np.abs(R - 2.0) <= 0.2)])
    assert settling_time_trend(T, R) < DITHER_PERIOD_S / 2


def test_implied_final_range_inverts_eq_4_1_as_the_robot_computed_it():
    R = implied_final_range("model-guided", 0.6)
    assert R**2 * TABLE_5_8_PN["model-guided"][1] * 3.14 / 360 == pytest.approx(
        TABLE_5_9_FOV["model-guided"][1])


def test_segment_views_see_a_segment_through_the_edge_beams_first():
    layout = "10:white_wall:-100:2;10:smooth_metal:2:3;10:wood_wall_mix:3:100"
    t = np.arange(0.0, 40.0, 0.1)
    y = 0.1 * t  # 0.1 m/s along the wall, 4 m away
    x = np.full_like(t, 6.0)
    J = np.where((y > 2) & (y < 3), 50.0, 10.0)
    wall, metal, mix = segment_views(t, x, y, J, layout)
    reach = 4.0 * np.tan(np.deg2rad(9.5))
    assert metal.first_seen_s == pytest.approx((2 - reach) / 0.1, abs=0.11)
    assert mix.centre_reached_s == pytest.approx(30.0, abs=0.11)
    assert metal.in_view_s == pytest.approx((1 + 2 * reach) / 0.1, abs=0.3)
    assert metal.abnormal_fraction == pytest.approx(1 / (1 + 2 * reach), abs=0.02)
    assert wall.first_seen_s == 0.0


def _cuts(rng, n: int) -> list[tuple[int, int]]:
    """n samples cut into blocks at random places (empty blocks included)."""
    at = sorted([0, n, *rng.integers(0, n + 1, rng.integers(0, 30)).tolist()])
    return list(zip(at, at[1:], strict=False))


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 300, 1000, 8193, 20001])
def test_the_streaming_forms_are_numpys_over_the_whole_arrays_whatever_the_blocks(n):
    """What every metric is computed with (lidar_esc.metrics reads results.csv in blocks):
    numpy's own pairwise mean, the centred mean, stays_within and both settling times, value
    for value (tests/metrics_reference.py), however the samples are cut into blocks."""
    from models.run_metrics import CentredMean, PairwiseMean, Settling, StaysWithin
    from tests import metrics_reference as ref

    rng = np.random.default_rng(n)
    t = np.round(np.cumsum(rng.choice([0.1, 0.1, 0.2, 0.7], n)), 10)
    x = (2.0 + np.cumsum(rng.normal(0, 0.05, n)) + 0.3 * np.sin(0.5 * t)) * 10 ** rng.uniform(
        -2, 2)
    mean = PairwiseMean(n)
    for a, b in _cuts(rng, n):
        mean.add(x[a:b])
    assert mean.value == (float(x.mean()) if n else None)
    for window in (0.35, DITHER_PERIOD_S):
        centred = CentredMean(window)
        got = [centred.add(t[a:b], x[a:b])[1] for a, b in _cuts(rng, n)] + [centred.finish()[1]]
        assert np.concatenate(got).tobytes() == ref.centred_mean(t, x, window).tobytes()
    target, band = (float(x.mean()), float(x.std()) * rng.uniform(0.3, 3.0)) if n else (0, 1)
    hit = StaysWithin(target, band)
    for a, b in _cuts(rng, n):
        hit.add(t[a:b], x[a:b])
    assert hit.value == ref.stays_within(t, x, target, band)
    settling = Settling(n)
    for a, b in _cuts(rng, n):
        settling.first(t[a:b], x[a:b])
    settling.start_second()
    for a, b in _cuts(rng, n):
        settling.second(t[a:b], x[a:b])
    assert settling.result() == ref.settling(t, x)
