"""The standard normal CDF in numpy and the standard library, so that the FMUs need no scipy."""

from __future__ import annotations

import math

import numpy as np

_ERFC = np.frompyfunc(math.erfc, 1, 1)


def ndtr(x) -> np.ndarray:
    """Phi(x) = erfc(-x / sqrt 2) / 2, elementwise (scipy.special.ndtr's definition)."""
    x = np.asarray(x, dtype=float)
    return 0.5 * np.asarray(_ERFC(-x / math.sqrt(2.0)), dtype=float)
