"""The link budget of one LiDAR beam: what fraction of the calibration signal comes back.

    S = rho(material, incidence) * 10^-OD * exp(-2 gamma R) * (1 m / R)^2

* ``rho``: the target's returned power relative to the wooden door at normal incidence (the
  calibration target of thesis 5.2), from ``models.materials``; thesis Eq. 2.4.
* ``10^-OD``: the ND filter on the emitter (thesis Eq. 2.11; thesis-facts: filters cover the
  emitter only, so the light crosses them once).
* ``exp(-2 gamma R)``: two-way Beer-Lambert extinction of fog or rain (thesis Eq. 2.8), with
  gamma = ln(20) / MOR (the meteorological optical range is where a beam falls to 5 %).
* ``(1 m / R)^2``: an extended target that fills the beam (thesis Eqs. 2.3 and 2.4).

S is dimensionless: 1 is the door at 1 m through clear air and no filter. The LS02A turns S
into its reported intensity through its detector response (``models.detector``).
"""

from __future__ import annotations

import math

import numpy as np

LN20 = math.log(20.0)


def extinction_from_visibility(visibility_m: float) -> float:
    """gamma (1/m) from the meteorological optical range: exp(-gamma V) = 0.05.

    An infinite visibility is clear air (gamma = 0).
    """
    if not visibility_m > 0.0:  # also rejects NaN
        raise ValueError(f"visibility must be positive, got {visibility_m}")
    return 0.0 if math.isinf(visibility_m) else LN20 / visibility_m


def log10_signal(rho: np.ndarray, od: float, gamma: float, R: np.ndarray) -> np.ndarray:
    """log10 S of each beam; -inf where rho is 0 (nothing comes back)."""
    rho = np.asarray(rho, dtype=float)
    R = np.asarray(R, dtype=float)
    with np.errstate(divide="ignore"):
        log_rho = np.log10(rho)
    return log_rho - od - (2.0 * gamma / math.log(10.0)) * R - 2.0 * np.log10(R)


def signal(rho: np.ndarray, od: float, gamma: float, R: np.ndarray) -> np.ndarray:
    """S itself (see the module docstring)."""
    return 10.0 ** log10_signal(rho, od, gamma, R)
