"""The simulated sensor against the thesis's real data: Tables 5.1, 5.2 and the deployed EI net."""

import numpy as np
import pytest

from models.calibration import check_od
from models.collect import collect
from models.ei_classifier import THESIS_WEIGHTS, MLPWeights
from models.thesis_tables import EI_OF_OD, THESIS_ODS


@pytest.fixture(scope="module")
def checks():
    return {od: check_od(od, seed=11) for od in THESIS_ODS}


@pytest.mark.parametrize("od", THESIS_ODS)
def test_power2_refit_reproduces_table_5_1_within_1_percent_where_it_is_monotone(checks, od):
    assert checks[od].power2_rms_rel_monotone < 0.01


@pytest.mark.parametrize("od", THESIS_ODS)
def test_power2_refit_over_the_whole_range_within_1_5_percent(checks, od):
    """Below 0.72 m Table 5.1's OD 1.5 and 1.9 curves cross by up to 11 %; a monotone sensor
    meets them halfway, so there the refit can only be as close as half that disagreement."""
    assert checks[od].power2_rms_rel < 0.015


@pytest.mark.parametrize("od", THESIS_ODS)
def test_point_number_follows_table_5_2_within_1_5_points(checks, od):
    assert checks[od].pn_rms < 1.5


def test_thesis_classifier_recognizes_simulated_door_scans():
    """Real-data evidence: >= 80 % of simulated scans get their true EI from the robot's net.

    The thesis's own fitted curves, fed to the same net, score 82.4 %: that is the ceiling.
    """
    w = MLPWeights.load(THESIS_WEIGHTS)
    correct = total = 0
    per_od = {}
    for od in THESIS_ODS:
        rows = [r for r in collect(od, seed=21, max_m=4.5) if r["valid"]]
        X = np.array([(r["R"], r["I"], r["beta"], r["PN"]) for r in rows])
        hits = int((w.predict(X) == EI_OF_OD[od]).sum())
        per_od[od] = hits / len(rows)
        correct, total = correct + hits, total + len(rows)
    assert correct / total >= 0.80, per_od
