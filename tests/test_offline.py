import numpy as np
import pytest

from models.cost import COST_PRESETS, cost_preset
from models.features import fov
from models.offline import (
    PNFit,
    fit_pn_piecewise,
    fit_power2,
    optimal_range,
    optimal_ranges,
    per_ei,
    power2,
    thesis_models,
)
from models.thesis_tables import TABLE_5_1, TABLE_5_2, TABLE_5_4_PER_EI


def test_cost_presets_are_eq_5_1_and_the_deployed_code():
    assert COST_PRESETS["eq5.1"].weights == pytest.approx((0.05, 0.4, 1.0))
    assert COST_PRESETS["eq5.1"].I_star == 300
    deployed = COST_PRESETS["deployed"]
    I, PN, F = 523.0, 17.0, 2.2
    assert deployed(I, PN, F) == pytest.approx(0.5 * (I / 10 - 40) ** 2 + 0.4 * (PN - 20) ** 2 - F)
    with pytest.raises(ValueError, match="valid"):
        cost_preset("eq5.2")


def test_power2_fit_recovers_parameters():
    R = np.linspace(0.5, 4.5, 200)
    rng = np.random.default_rng(0)
    for p in TABLE_5_1.values():
        I = power2(R, *p) * (1 + 0.002 * rng.standard_normal(R.size))
        a, b, c = fit_power2(R, I)
        np.testing.assert_allclose(power2(R, a, b, c), power2(R, *p), rtol=0.01)


def test_pn_piecewise_fit_recovers_table_5_2():
    R = np.linspace(0.5, 4.5, 400)
    for od in (1.3, 1.5, 1.9):
        spec = TABLE_5_2[od]
        truth = PNFit(spec["break"], spec["tail"])
        fit = fit_pn_piecewise(R, truth(R))
        assert fit.break_m == pytest.approx(spec["break"], abs=0.02)
        assert len(fit.tail) == len(spec["tail"])  # BIC picks Table 5.2's degree
        np.testing.assert_allclose(fit(R), truth(R), atol=0.05)
    flat = fit_pn_piecewise(R, np.full_like(R, 20.0))
    assert flat.tail is None


def test_fov_is_table_5_3():
    R = np.linspace(0.5, 4.5, 9)
    np.testing.assert_allclose(fov(R, 20), 0.1745 * R**2, rtol=1e-3)  # thesis Table 5.3


def test_deployed_cost_reproduces_table_5_4_per_ei():
    """Table 5.4 follows the deployed cost, not Eq. 5.1 (thesis-facts); EI1 sits at R_max."""
    per_od = optimal_ranges(thesis_models(), cost_preset("deployed"))
    got = per_ei(per_od)
    for ei in (2, 3, 4):
        assert got[ei] == pytest.approx(TABLE_5_4_PER_EI[ei], abs=0.11)
    assert got[1] == pytest.approx(4.7)  # Table 5.4 says 5 m, beyond the 4.7 m limit
    eq51 = per_ei(optimal_ranges(thesis_models(), cost_preset("eq5.1")))
    assert eq51[2] == pytest.approx(4.7)  # OD 0.6 intensity never falls to 300: pinned


def test_optimal_range_stays_in_bounds_and_is_the_minimum():
    m = thesis_models()[1.9]
    cost = cost_preset("deployed")
    R, J = optimal_range(m, cost, 0.5, 4.7)
    grid = np.linspace(0.5, 4.7, 5000)
    assert 0.5 <= R <= 4.7
    assert J <= m.cost(cost, grid).min() + 1e-9
