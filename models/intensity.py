"""Calibrated intensity response of the LS02A-like sensor.

Table 5.1 gives the *observed* mean intensity of valid returns on the wooden door at seven ODs.
This module turns it into a per-beam response:

* ``observed_mean(r, od)``: Table 5.1 for any OD. Between two tabulated ODs the two curves are
  interpolated linearly in OD; outside [0, 1.9] the curve is extrapolated log-linearly in OD from
  the two end curves (received power falls by a decade per OD and the LS02A intensity is a
  compressed function of it, so a constant log-ratio per OD is the simplest continuous choice).
* Detection fades: a beam's detection signal is its mean intensity times a log-normal speckle
  factor exp(sigma z), and it returns only when that signal exceeds the detector threshold T.
  The intensity it then reports is the speckle-averaged spot intensity, so E[I | valid] stays
  the Table 5.1 curve while the return probability Phi(ln(I / T) / sigma) gives PN(R). T and
  sigma were fitted by least squares to Table 5.2 over all seven ODs (fit: T = 243.5,
  sigma = 0.202; PN RMS <= 0.61 points; see ``tests/test_sensor_calibration.py``). A return
  probability that depends on the observed intensity alone is what the thesis's own data show:
  at OD 1.3, 1.5 and 1.9 the PN losses line up when plotted against I rather than R.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from models.thesis_tables import TABLE_5_1, THESIS_ODS

_ODS = np.array(THESIS_ODS)
_A = np.array([TABLE_5_1[o][0] for o in THESIS_ODS])[:, None]
_B = np.array([TABLE_5_1[o][1] for o in THESIS_ODS])[:, None]
_C = np.array([TABLE_5_1[o][2] for o in THESIS_ODS])[:, None]

def observed_mean(r: np.ndarray, od: np.ndarray) -> np.ndarray:
    """Mean intensity of valid returns on the wooden door at range r and optical density od."""
    r = np.asarray(r, dtype=float)
    od = np.broadcast_to(np.asarray(od, dtype=float), r.shape)
    curves = _A * r.reshape(1, -1) ** _B + _C  # 7 x n
    odf = od.reshape(-1)
    i = np.clip(np.searchsorted(_ODS, odf, side="right") - 1, 0, len(_ODS) - 2)
    w = (odf - _ODS[i]) / (_ODS[i + 1] - _ODS[i])
    cols = np.arange(odf.size)
    lo, hi = curves[i, cols], curves[i + 1, cols]
    inside = (1.0 - w) * lo + w * hi
    # More attenuation never brightens a return, even where two fitted curves cross.
    gain_low = np.maximum(curves[0, cols] / curves[1, cols], 1.0)
    loss_high = np.minimum(curves[-1, cols] / curves[-2, cols], 1.0)
    below = curves[0, cols] * gain_low ** (-odf / 0.2)
    above = curves[-1, cols] * loss_high ** ((odf - 1.9) / 0.4)
    out = np.where(odf < 0.0, below, np.where(odf > _ODS[-1], above, inside))
    return out.reshape(r.shape)


def return_probability(observed: np.ndarray, threshold: float, sigma: float) -> np.ndarray:
    """P(I exp(sigma z) > T) for z ~ N(0, 1): the chance that a beam is detected."""
    observed = np.asarray(observed, dtype=float)
    margin = np.log(np.maximum(observed, 1e-300) / threshold) / sigma
    return ndtr(np.where(observed > 0.0, margin, -np.inf))
