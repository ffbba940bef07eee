"""Numbers published in the thesis, chapter 5, kept in one place.

Every table here is transcribed from ``shared/thesis.md``; nothing is derived.
"""

from __future__ import annotations

import numpy as np

#: The seven ND-filter optical densities of the experiments (thesis 5.2).
THESIS_ODS: tuple[float, ...] = (0.0, 0.2, 0.6, 0.8, 1.3, 1.5, 1.9)

#: thesis Table 5.1: Power2 fit I(R) = a R^b + c on the wooden door, per OD.
TABLE_5_1: dict[float, tuple[float, float, float]] = {
    0.0: (1017.0, -1.331, 332.9),
    0.2: (805.0, -1.608, 363.0),
    0.6: (633.8, -1.805, 361.0),
    0.8: (511.2, -1.27, 289.1),
    1.3: (627.8, -0.6951, 63.34),
    1.5: (658.0, -0.5729, -42.74),
    1.9: (448.0, -1.049, 118.8),
}

#: thesis Table 5.2: PN(R) = 20 for R <= break, then a polynomial tail (highest power first).
#: ``None`` means the thesis gives no tail (PN stays 20 up to ``valid_to``).
TABLE_5_2: dict[float, dict] = {
    0.0: {"break": 4.5, "tail": None, "valid_to": 4.5},
    0.2: {"break": 4.5, "tail": None, "valid_to": 4.5},
    0.6: {"break": 4.5, "tail": None, "valid_to": 4.5},
    0.8: {"break": 4.5, "tail": None, "valid_to": 4.5},
    1.3: {"break": 3.0, "tail": (-4.791, 33.04, -37.5), "valid_to": None},
    1.5: {"break": 2.7, "tail": (-5.645, 34.21), "valid_to": None},
    1.9: {"break": 2.0, "tail": (-5.296, 28.14), "valid_to": None},
}

#: thesis Table 5.4: off-line optimal range per OD, and the value used per EI.
TABLE_5_4_PER_OD: dict[float, float] = {
    0.0: 5.0, 0.2: 5.0, 0.6: 3.78, 0.8: 3.34, 1.3: 2.72, 1.5: 2.1, 1.9: 1.56,
}
TABLE_5_4_PER_EI: dict[int, float] = {1: 5.0, 2: 3.34, 3: 2.1, 4: 1.56}

#: EI classes (thesis 5.2): each EI covers these ODs.
EI_OF_OD: dict[float, int] = {0.0: 1, 0.2: 1, 0.6: 2, 0.8: 2, 1.3: 3, 1.5: 3, 1.9: 4}

#: thesis-facts: the deployed classifier was trained on this many real LS02A scans.
THESIS_EI_TRAINING_SCANS = 15_062

#: thesis-facts: the look-up table the deployed ESC node used, EI1..EI4.
DEPLOYED_LOOKUP: dict[int, float] = {1: 4.7, 2: 3.34, 3: 2.1, 4: 1.56}

#: thesis Tables 5.5 to 5.9 at OD 0 / 0.6 / 1.3 / 1.9 (model-guided, ESC-only).
TABLE_5_5_SETTLING_S = {"model-guided": (27, 14, 4, 17), "esc-only": (63, 175, 40, 35)}
TABLE_5_6_COST = {"model-guided": (16.4, 10.6, 0.9, 7.3), "esc-only": (17.6, 3.2, 40.8, 11.2)}
TABLE_5_7_INTENSITY = {"model-guided": (460, 449, 420, 428), "esc-only": (476, 433, 404, 407)}
TABLE_5_8_PN = {"model-guided": (18, 19.1, 20, 20), "esc-only": (19, 19.4, 19.1, 19.9)}
TABLE_5_9_FOV = {"model-guided": (3.4, 3.1, 1.3, 0.6), "esc-only": (3.5, 3.3, 1.2, 0.6)}
TABLE_5_5_ODS: tuple[float, ...] = (0.0, 0.6, 1.3, 1.9)


def ei_of_od(od: float) -> int:
    """EI class of an OD (thesis 5.2); between tabulated ODs the nearest one decides."""
    nearest = min(THESIS_ODS, key=lambda o: abs(o - od))
    return EI_OF_OD[nearest]


def table_5_1_intensity(od: float, R: np.ndarray | float) -> np.ndarray:
    """Table 5.1's Power2 curve for a tabulated OD."""
    a, b, c = TABLE_5_1[od]
    return a * np.asarray(R, dtype=float) ** b + c


def table_5_2_pn(od: float, R: np.ndarray | float) -> np.ndarray:
    """Table 5.2's piecewise PN curve for a tabulated OD, clipped to [0, 20].

    Where the thesis gives no data (beyond ``valid_to``) the value is NaN.
    """
    spec = TABLE_5_2[od]
    R = np.asarray(R, dtype=float)
    tail = np.polyval(spec["tail"], R) if spec["tail"] is not None else np.full_like(R, 20.0)
    pn = np.clip(np.where(R <= spec["break"], 20.0, tail), 0.0, 20.0)
    if spec["valid_to"] is not None:
        pn = np.where(R <= spec["valid_to"], pn, np.nan)
    return pn


def implied_final_range(method: str, od: float) -> float:
    """The final range Tables 5.8 and 5.9 imply through Eq. 4.1, FOV = R^2 PN pi / 360, with
    the robot's own 3.14 for pi (its prc_pub.cpp)."""
    i = TABLE_5_5_ODS.index(od)
    return float(np.sqrt(360.0 * TABLE_5_9_FOV[method][i] / (3.14 * TABLE_5_8_PN[method][i])))
