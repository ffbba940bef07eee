"""The off-line optimum table (Table 5.4) from the thesis's curves or from fitted ones."""

from __future__ import annotations

import functools

from models.collect import collect, valid_arrays
from models.cost import cost_preset
from models.offline import fitted_model, optimal_ranges, per_ei, thesis_models
from models.thesis_tables import EI_OF_OD, TABLE_5_4_PER_EI, TABLE_5_4_PER_OD, THESIS_ODS


@functools.lru_cache(maxsize=32)
def door_sweep(od: float, seed: int = 0, target: str = "wooden_door") -> tuple:
    """(R, I, PN) of a ``collect`` sweep's valid scans (the report fits the same sweeps twice)."""
    return valid_arrays(collect(od, target, seed=seed))


@functools.lru_cache(maxsize=4)
def fitted_models(seed: int = 0, target: str = "wooden_door") -> dict:
    """Fit I(R) and PN(R) to a ``collect`` sweep at each OD."""
    return {od: fitted_model(*door_sweep(od, seed, target))[0] for od in THESIS_ODS}


def offline_table(source: str, cost: str, r_min: float = 0.5, r_max: float = 4.7,
                  seed: int = 0) -> dict:
    models = thesis_models() if source == "thesis" else fitted_models(seed)
    per_od = optimal_ranges(models, cost_preset(cost), r_min, r_max)
    return {
        "models": source, "cost": cost, "r_min_m": r_min, "r_max_m": r_max,
        "per_od": {str(od): R for od, R in per_od.items()},
        "rows": {str(od): {"ei": EI_OF_OD[od], "R_hat_m": R, "thesis_m": TABLE_5_4_PER_OD[od]}
                 for od, R in per_od.items()},
        "per_ei": {str(ei): {"R_hat_m": R, "thesis_m": TABLE_5_4_PER_EI[ei]}
                   for ei, R in per_ei(per_od).items()},
    }
