"""How closely the simulated sensor reproduces the thesis's real data (Tables 5.1, 5.2, EI net)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from models.collect import collect, valid_arrays
from models.ei_classifier import THESIS_WEIGHTS, MLPWeights
from models.offline import fit_power2, power2
from models.thesis_tables import EI_OF_OD, THESIS_ODS, table_5_1_intensity, table_5_2_pn


@dataclass(frozen=True)
class ODCheck:
    od: float
    power2_rms_rel: float  # refit vs Table 5.1 over scans with PN >= 10
    power2_rms_rel_monotone: float  # the same where Table 5.1 itself is monotone in OD
    pn_rms: float  # PN vs Table 5.2 over valid scans where the table is defined
    thesis_ei_accuracy: float  # the robot's classifier on scans 0.5 to 4.5 m


@functools.lru_cache(maxsize=32)  # the report asks twice (data fitting, the classifier)
def check_od(od: float, seed: int = 11, target: str = "wooden_door") -> ODCheck:
    R, I, PN = valid_arrays(collect(od, target, seed=seed))
    use = PN >= 10
    fitted = power2(R[use], *fit_power2(R[use], I[use]))
    thesis_I = table_5_1_intensity(od, R[use])
    rel2 = ((fitted - thesis_I) / thesis_I) ** 2
    power2_rms = float(np.sqrt(np.mean(rel2)))
    monotone = table_5_1_monotone(R[use])
    power2_rms_mono = float(np.sqrt(np.mean(rel2[monotone])))
    thesis_pn = table_5_2_pn(od, R)
    known = ~np.isnan(thesis_pn)
    pn_rms = float(np.sqrt(np.mean((PN[known] - thesis_pn[known]) ** 2)))
    near = R <= 4.5 * 1.006  # 0.5 to 4.5 m of distance
    X = np.column_stack((R, I, R * R * I, PN))[near]
    acc = float((MLPWeights.load(THESIS_WEIGHTS).predict(X) == EI_OF_OD[od]).mean())
    return ODCheck(od, power2_rms, power2_rms_mono, pn_rms, acc)


def table_5_1_monotone(R: np.ndarray) -> np.ndarray:
    """Where Table 5.1's seven curves never brighten with OD (all but OD 1.5/1.9 below 0.72 m)."""
    curves = np.array([table_5_1_intensity(od, R) for od in THESIS_ODS])
    return np.all(np.diff(curves, axis=0) <= 0.0, axis=0)
