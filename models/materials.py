"""Target materials: one documented table of reflectivities relative to the wooden door.

The wooden door is the calibration target of thesis 5.2 (Tables 5.1 and 5.2), so its relative
reflectivity is 1 by definition. The others are relative *returned power* ratios, chosen from
typical 800 nm diffuse reflectances (varnished light wood ~0.5, white paper ~0.8, matte white
paint ~0.7, bead-blasted aluminium ~0.3 diffuse). The sensor applies a ratio rho as an equivalent
optical density -log10(rho), the same way it applies ND filters and fog, so one calibrated
response covers all three.

Smooth metal is specular: it returns strongly only within a narrow lobe around normal incidence
(Experiment II, the bottom of the door) and almost nothing elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Material:
    """Relative reflectivity of a target: a diffuse part and an optional specular lobe."""

    name: str
    diffuse: float
    specular_peak: float = 0.0
    specular_lobe_deg: float = 1.0

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        """Relative returned power at the given angle of incidence (radians from the normal)."""
        cos = np.cos(incidence_rad)
        rho = self.diffuse * np.clip(cos, 0.0, None)
        if self.specular_peak > 0.0:
            lobe = np.deg2rad(self.specular_lobe_deg)
            rho = rho + self.specular_peak * np.exp(-0.5 * (incidence_rad / lobe) ** 2)
        return rho


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material("wooden_door", 1.0),
        Material("white_paper", 1.6),
        Material("white_wall", 1.4),
        Material("matte_metal", 0.6),
        Material("smooth_metal", 0.002, specular_peak=20.0, specular_lobe_deg=1.0),
        # thesis 5.3.2: the beam straddles the wood board and the white wall.
        Material("wood_wall_mix", 1.2),
    )
}


def material(name: str) -> Material:
    """Look a material up by name, with the valid names in the error."""
    try:
        return MATERIALS[name]
    except KeyError:
        valid = ", ".join(MATERIALS)
        raise ValueError(f"unknown target {name!r}; valid targets: {valid}") from None
