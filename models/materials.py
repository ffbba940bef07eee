"""Target materials: one table of reflectances relative to the wooden door, with their sources.

A material's ``reflectivity(incidence)`` is its returned power at that angle of incidence,
relative to the door at normal incidence (the door is the calibration target of thesis 5.2, so
it is 1 by definition). Two angular behaviours:

* **Lambertian**: rho cos(incidence) (Lambert's cosine law).
* **Specular lobe over a diffuse floor**: rho_d cos(incidence) + rho_s exp(-tan^2(incidence) /
  m^2). A smooth surface is a set of facets with RMS slope m (Beckmann and Spizzichino 1963;
  Torrance and Sparrow 1967); a facet returns the beam to the sensor only if it faces it, so
  the backscattered lobe is the slope distribution at slope tan(incidence).

A **mixture** (the wood board and white wall junction of thesis 5.3.2) is a beam footprint that
falls on several materials: each beam returns the footprint-weighted sum of its parts'
reflectivities at that beam's own incidence.

Reflectance sources: SICK LD-LRS operating instructions (8016506/1G07/2020-11-08) section 3.4.4,
Table 3, typical remission relative to SICK's white standard: untreated wood 40 %, matte white
paper 80 %, white plaster 100 %, shiny stainless steel 120 to 150 % (at normal incidence). The
door's own remission at 792 nm is not published; varnished light wood is brighter in the near
infrared than untreated, soiled fir, and we take it as 65 % of SICK's white.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DOOR_REMISSION = 0.65  # of SICK's white standard; see the module docstring


@dataclass(frozen=True)
class Material:
    """Returned power relative to the door: a Lambertian part and an optional specular lobe."""

    name: str
    diffuse: float
    specular: float = 0.0  # lobe peak at normal incidence, relative to the door
    slope_rms_rad: float = 0.05  # RMS facet slope m of the lobe
    source: str = ""

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        """Relative returned power at each beam's angle of incidence (radians from the normal)."""
        cos = np.cos(incidence_rad)
        rho = self.diffuse * np.clip(cos, 0.0, None)
        if self.specular > 0.0:
            tan2 = np.tan(np.where(cos > 0.0, incidence_rad, 0.0)) ** 2
            lobe = np.exp(-tan2 / self.slope_rms_rad**2)
            rho = rho + np.where(cos > 0.0, self.specular * lobe, 0.0)
        return rho


@dataclass(frozen=True)
class Mixture:
    """A beam footprint on several materials: (material name, footprint fraction) pairs."""

    name: str
    parts: tuple[tuple[str, float], ...]
    source: str = ""

    def reflectivity(self, incidence_rad: np.ndarray) -> np.ndarray:
        return sum(w * MATERIALS[m].reflectivity(incidence_rad) for m, w in self.parts)


MATERIALS: dict[str, Material | Mixture] = {
    m.name: m
    for m in (
        Material("wooden_door", 1.0, source="the calibration target of Tables 5.1 and 5.2"),
        Material("white_paper", 0.80 / DOOR_REMISSION,
                 source="SICK Table 3: matte white paper 80 %"),
        # A painted corridor wall, well below SICK's brilliant plaster (100 %): along it the
        # thesis found the cost "already small" at OD 0 (5.3.2). A wall brighter than the door
        # gives J above J_stab = 30 at the 4.7 m look-up range, so we take it as the door.
        Material("white_wall", 0.65 / DOOR_REMISSION,
                 source="thesis 5.3.2: the cost along it was already small at OD 0"),
        Material("matte_metal", 0.40 / DOOR_REMISSION,
                 source="matte silver metal (the bin of 5.3.2), diffuse like SICK's wood, 40 %"),
        # Shiny stainless steel returns 120 to 150 % at normal incidence (SICK). The thesis saw
        # little response to it at OD 0, 0.6 and 1.3 (5.3.2); a mirror finish, which returns
        # nothing off its lobe, cannot give that, so the plate keeps a brushed finish's diffuse
        # haze of 26 % of SICK's white and a 3-degree (m = 0.05) lobe for the rest.
        Material("smooth_metal", 0.26 / DOOR_REMISSION, specular=(1.35 - 0.26) / DOOR_REMISSION,
                 slope_rms_rad=0.05,
                 source="SICK Table 3: shiny stainless 120 to 150 % at normal incidence"),
    )
}
MATERIALS["wood_wall_mix"] = Mixture(
    "wood_wall_mix", (("wooden_door", 0.5), ("white_wall", 0.5)),
    source="thesis 5.3.2: the beam's height is at the junction of wood board and white wall")


def material(name: str) -> Material | Mixture:
    """Look a material up by name, with the valid names in the error."""
    try:
        return MATERIALS[name]
    except KeyError:
        valid = ", ".join(MATERIALS)
        raise ValueError(f"unknown target {name!r}; valid targets: {valid}") from None
