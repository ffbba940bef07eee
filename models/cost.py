"""The detection-quality cost J (thesis Eq. 3.2) and its two named presets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cost:
    """J = a1 e1 (I - I*)^2 + a2 e2 (PN - PN*)^2 - (1 - a1 - a2) e3 FOV   (thesis Eq. 3.2)."""

    alpha1: float
    alpha2: float
    eta1: float
    eta2: float
    eta3: float
    I_star: float
    PN_star: float = 20.0

    @property
    def weights(self) -> tuple[float, float, float]:
        """(w_I, w_PN, w_FOV) of J = w_I (I - I*)^2 + w_PN (PN - PN*)^2 - w_FOV FOV."""
        return (self.alpha1 * self.eta1, self.alpha2 * self.eta2,
                (1.0 - self.alpha1 - self.alpha2) * self.eta3)

    def __call__(self, I, PN, FOV):
        w_i, w_pn, w_fov = self.weights
        return (w_i * (np.asarray(I) - self.I_star) ** 2
                + w_pn * (np.asarray(PN) - self.PN_star) ** 2 - w_fov * np.asarray(FOV))

    def of_scan(self, I: float, PN: float, FOV: float) -> float:
        """``float(self(I, PN, FOV))`` for one scan's floats, in plain float arithmetic: the
        same operations in the same order (numpy's x ** 2 is x * x)."""
        w_i, w_pn, w_fov = self.weights
        di, dp = I - self.I_star, PN - self.PN_star
        return w_i * (di * di) + w_pn * (dp * dp) - w_fov * FOV


COST_PRESETS: dict[str, Cost] = {
    # thesis Eq. 5.1: J = 0.05 (I - 300)^2 + 0.4 (PN - 20)^2 - FOV
    "eq5.1": Cost(alpha1=0.5, alpha2=0.4, eta1=0.1, eta2=1.0, eta3=10.0, I_star=300.0),
    # thesis-facts, the robot's code: J = 0.5 (I/10 - 40)^2 + ... = 0.005 (I - 400)^2 + ...
    "deployed": Cost(alpha1=0.5, alpha2=0.4, eta1=0.01, eta2=1.0, eta3=10.0, I_star=400.0),
}


def cost_preset(name: str) -> Cost:
    try:
        return COST_PRESETS[name]
    except KeyError:
        valid = ", ".join(COST_PRESETS)
        raise ValueError(f"unknown cost preset {name!r}; valid: {valid}") from None
